"""Local game videos -> a PassiveDataset of 84 x 84 grayscale frames (the paper's YouTube Atari data).

A manifest lists the videos with the columns of the paper's appendix table (:data:`MANIFEST_COLUMNS`):

- ``game`` and ``video_id``: the file is ``{video_dir}/{video_id}.mp4`` (or ``.webm``, ``.mkv``; the first
  that exists, in that order);
- ``clip_window`` ``(x1, y1, x2, y2)``: the game area in pixels of the decoded frame, ``x2``/``y2``
  exclusive (the crop is ``frame[y1:y2, x1:x2]``; a window may end at the frame's width/height); default
  the whole frame;
- ``start_frame``, ``end_frame``: the video frames ``start <= i < end`` are used (default 0 and the end of
  the video; a video that ends before ``end_frame`` is used to its end);
- ``frame_skip`` (1, 2 or 4, default 1): each group of ``frame_skip`` consecutive frames gives one dataset
  frame, the pixel-wise max of the group's last two grayscale frames (as Gymnasium's ``AtariPreprocessing``
  max-pools the last two emulator frames); an incomplete last group is dropped.

Each kept frame is cropped (a view), converted to grayscale (the decoder's luma plane through a lookup table
fitted per video to ``cv2.cvtColor``'s BGR to gray, where that reproduces it, else ``cvtColor``) and resized to
``size x size`` with ``cv2.INTER_AREA`` straight into the preallocated output; frames a group skips are
only grabbed, never converted. A video is one episode (a terminal at its end only), its frames labelled
with the video as their source; observations are ``frame_stack`` frames stacked by index. Manifests are
YAML (a list of rows, or a mapping with a ``videos`` list) or CSV (a header row of column names).

A video file that exists but cannot be opened, announces frames of which none decodes, or ends well before
the frame count its container announces (:data:`TRUNCATION_TOLERANCE`) raises :class:`CorruptVideoError`
naming the file ("truncated or corrupt"); the first two are skipped like a missing video unless ``strict``,
the last is always an error (its frames are partly decoded by then).
"""

from __future__ import annotations

import csv
import dataclasses
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm.auto import tqdm

from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.errors import CorruptFileError

MANIFEST_COLUMNS = ("game", "video_id", "clip_window", "start_frame", "end_frame", "frame_skip")
#: Other spellings accepted in manifest headers (the paper's table says "Video Link"), after normalising
#: case, spaces and hyphens.
COLUMN_ALIASES = {
    "video_link": "video_id",
    "video": "video_id",
    "clip": "clip_window",
    "start": "start_frame",
    "end": "end_frame",
    "skip": "frame_skip",
}
VIDEO_EXTENSIONS = ("mp4", "webm", "mkv")
FRAME_SKIPS = (1, 2, 4)
YAML_KEYS = ("videos", "description", "source")
_MAX_INITIAL_FRAMES = 1 << 17
#: A decode that stops more than max(frames, fraction x announced) frames before the end the container
#: announces means a truncated file; container counts are estimates (duration x fps), hence the slack.
TRUNCATION_TOLERANCE = (10, 0.02)
_ID_PATTERN = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _import_cv2() -> Any:
    """Import OpenCV or explain how to install it."""
    try:
        import cv2
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError('video ingestion needs OpenCV: pip install "sb3-icvf[atari]"') from e
    return cv2


class VideoReadError(ValueError):
    """A video file that is missing, cannot be opened or holds no frames (skipped unless ``strict``)."""


class CorruptVideoError(CorruptFileError, VideoReadError):
    """A video file that exists but is truncated or corrupt: a :class:`CorruptFileError` naming the file and
    a :class:`VideoReadError` (skipped unless ``strict`` when found on opening)."""


def _corrupt_video(spec: VideoSpec, path: Path, why: str) -> CorruptVideoError:
    """The error for video ``spec`` at ``path`` that is truncated or corrupt, ``why`` saying how it shows."""
    return CorruptVideoError(path, "video file", f"video {spec.video_id!r}: {why}")


def _int(value: Any, name: str, where: str) -> int:
    """``value`` as an int (ints, integral floats, digit strings), else a ValueError naming ``name``."""
    if isinstance(value, bool):
        raise ValueError(f"{where}: {name} must be an integer, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {name} must be an integer, got {value!r}") from None
    if not number.is_integer():
        raise ValueError(f"{where}: {name} must be an integer, got {value!r}")
    return int(number)


@dataclass(frozen=True)
class VideoSpec:
    """One manifest row: which frames of which video become passive data (see the module docstring)."""

    video_id: str
    game: str = ""
    clip_window: tuple[int, int, int, int] | None = None
    start_frame: int = 0
    end_frame: int | None = None
    frame_skip: int = 1
    where: str = field(default="", compare=False, repr=False)  # e.g. "manifest.yaml row 3", for errors

    def __post_init__(self) -> None:
        where = self.where or f"video {self.video_id!r}"
        if not isinstance(self.video_id, str) or not _ID_PATTERN.match(self.video_id):
            raise ValueError(
                f"{where}: video_id must be a non-empty file stem of letters, digits, '_', '-' or '.', "
                f"got {self.video_id!r}"
            )
        object.__setattr__(self, "game", "" if self.game is None else str(self.game))
        if self.clip_window is not None:
            window = self.clip_window
            if isinstance(window, str):
                window = [w for w in re.split(r"[\s,;]+", window.strip("()[] ")) if w]
            if not isinstance(window, Sequence) or len(window) != 4:
                raise ValueError(
                    f"{where}: clip_window must be 4 integers x1, y1, x2, y2, got {self.clip_window!r}"
                )
            x1, y1, x2, y2 = (_int(v, "clip_window", where) for v in window)
            if not (0 <= x1 < x2 and 0 <= y1 < y2):
                raise ValueError(
                    f"{where}: clip_window {(x1, y1, x2, y2)} must have 0 <= x1 < x2 and 0 <= y1 < y2 "
                    "(x2, y2 exclusive)"
                )
            object.__setattr__(self, "clip_window", (x1, y1, x2, y2))
        start = _int(self.start_frame, "start_frame", where)
        if start < 0:
            raise ValueError(f"{where}: start_frame must be >= 0, got {start}")
        object.__setattr__(self, "start_frame", start)
        if self.end_frame is not None:
            end = _int(self.end_frame, "end_frame", where)
            if end <= start:
                raise ValueError(f"{where}: end_frame {end} must be greater than start_frame {start}")
            object.__setattr__(self, "end_frame", end)
        skip = _int(self.frame_skip, "frame_skip", where)
        if skip not in FRAME_SKIPS:
            raise ValueError(f"{where}: frame_skip must be one of {FRAME_SKIPS}, got {skip}")
        object.__setattr__(self, "frame_skip", skip)

    @property
    def name(self) -> str:
        """The source label of the video's frames: ``game/video_id`` (or the id when there is no game)."""
        return f"{self.game}/{self.video_id}" if self.game else self.video_id

    def to_dict(self) -> dict[str, Any]:
        """The manifest row (plain data, for metadata and YAML)."""
        row = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "where"}
        row["clip_window"] = None if self.clip_window is None else list(self.clip_window)
        return row


def _column(name: Any) -> str:
    key = re.sub(r"[\s\-]+", "_", str(name).strip().lower())
    return COLUMN_ALIASES.get(key, key)


def specs_from_rows(rows: Iterable[dict[str, Any]], source: str = "manifest") -> list[VideoSpec]:
    """Validate manifest rows (mappings of column -> value) into VideoSpecs; unknown columns are errors."""
    specs = []
    for i, row in enumerate(rows, start=1):
        where = f"{source} row {i}"
        if not isinstance(row, dict):
            raise ValueError(f"{where}: expected a mapping of columns {list(MANIFEST_COLUMNS)}, got {row!r}")
        values: dict[str, Any] = {}
        unknown = []
        for key, value in row.items():
            column = _column(key)
            if column not in MANIFEST_COLUMNS:
                unknown.append(str(key))
            elif column in values:
                raise ValueError(f"{where}: two columns mean {column!r} (one is {key!r})")
            else:
                values[column] = value
        if unknown:
            raise ValueError(
                f"{where}: unknown manifest columns {sorted(unknown)}; valid columns: {list(MANIFEST_COLUMNS)}"
            )
        values = {
            k: (None if v is None or (isinstance(v, str) and not v.strip()) else v) for k, v in values.items()
        }
        if values.get("video_id") is None:
            raise ValueError(f"{where}: no video_id")
        values = {k: v for k, v in values.items() if v is not None or k in ("clip_window", "end_frame")}
        specs.append(VideoSpec(**{**values, "video_id": str(values["video_id"])}, where=where))
    if not specs:
        raise ValueError(f"{source} lists no videos")
    return specs


def read_manifest(path: str | os.PathLike) -> list[VideoSpec]:
    """Read a YAML (``.yaml``/``.yml``) or CSV (``.csv``) manifest into VideoSpecs (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"manifest not found: {path}")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        loaded = yaml.safe_load(path.read_text())
        if isinstance(loaded, dict):
            unknown = sorted(str(k) for k in loaded if k not in YAML_KEYS)
            if unknown:
                raise ValueError(f"{path}: unknown top-level keys {unknown}; valid keys: {list(YAML_KEYS)}")
            loaded = loaded.get("videos")
        if not isinstance(loaded, list):
            raise ValueError(f"{path} must hold a list of video rows (or a mapping with a 'videos' list)")
        return specs_from_rows(loaded, path.name)
    if suffix == ".csv":
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if rows and None in rows[0]:
            raise ValueError(f"{path}: a row has more cells than the header has columns")
        return specs_from_rows(rows, path.name)
    raise ValueError(f"unsupported manifest format {path.suffix!r} for {path}; use .yaml, .yml or .csv")


def find_video(video_dir: str | os.PathLike, video_id: str) -> Path | None:
    """``{video_dir}/{video_id}.{mp4,webm,mkv}``, the first that exists, else None."""
    for ext in VIDEO_EXTENSIONS:
        candidate = Path(video_dir) / f"{video_id}.{ext}"
        if candidate.is_file():
            return candidate
    return None


class _Output:
    """A growable ``(N, size, size)`` uint8 frame buffer (doubling), so frames are resized straight into it."""

    def __init__(self, capacity: int, size: int) -> None:
        self.frames = np.empty((max(1, capacity), size, size), dtype=np.uint8)
        self.n = 0

    def next(self) -> np.ndarray:
        if self.n == len(self.frames):
            grown = np.empty((2 * len(self.frames), *self.frames.shape[1:]), dtype=np.uint8)
            grown[: self.n] = self.frames
            self.frames = grown
        self.n += 1
        return self.frames[self.n - 1]

    def result(self) -> np.ndarray:
        """The frames written so far (a view; copied when the buffer is more than 10% too large)."""
        out = self.frames[: self.n]
        return out.copy() if len(self.frames) > 1.1 * self.n + 16 else out


@dataclass
class _Opened:
    spec: VideoSpec
    path: Path
    capture: Any
    first: np.ndarray  # frame 0 (BGR), decoded to check the frame size
    frame_count: int  # from the container (may be approximate; 0 when unknown)
    gray: str = "bgr"  # how frames were turned grey: "bgr" (cvtColor) or "luma" (the decoder's luma plane)


def _open(spec: VideoSpec, video_dir: Path) -> _Opened:
    """Find, open and check one video: VideoReadError when unreadable, ValueError when it contradicts the spec."""
    cv2 = _import_cv2()
    path = find_video(video_dir, spec.video_id)
    if path is None:
        tried = ", ".join(f"{spec.video_id}.{ext}" for ext in VIDEO_EXTENSIONS)
        raise VideoReadError(f"video {spec.video_id!r} not found in {video_dir} (looked for {tried})")
    if path.stat().st_size == 0:
        raise _corrupt_video(spec, path, "the file is empty (0 bytes)")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise _corrupt_video(spec, path, "OpenCV cannot open it (or this OpenCV build lacks its codec)")
    ok, first = capture.read()
    if not ok or first is None or first.size == 0:
        announced = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        capture.release()
        if announced > 0:
            raise _corrupt_video(spec, path, f"its container announces {announced} frames but none decodes")
        raise VideoReadError(f"video {spec.video_id!r} ({path.name}) is empty: no frame could be decoded")
    if first.ndim != 3 or first.shape[2] != 3:
        capture.release()
        raise VideoReadError(
            f"video {spec.video_id!r} ({path.name}) decodes to frames of shape {first.shape}"
        )
    h, w = first.shape[:2]
    if spec.clip_window is not None:
        x1, y1, x2, y2 = spec.clip_window
        if x2 > w or y2 > h:
            capture.release()
            raise ValueError(
                f"video {spec.video_id!r} ({path.name}): clip window {spec.clip_window} lies outside its "
                f"{w}x{h} frame (x2 <= {w} and y2 <= {h} needed)"
            )
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    return _Opened(spec, path, capture, first, max(0, count))


#: The luma path is used when, on frame 0, the decoder's luma plane mapped through the fitted lookup table
#: is within these many grey levels of ``cvtColor``'s grey (mean absolute, and max over pixels).
LUMA_MEAN_TOLERANCE, LUMA_MAX_TOLERANCE = 1.5, 16


def _luma_capture(video: _Opened) -> tuple[Any, np.ndarray, np.ndarray] | None:
    """A second capture of ``video`` that yields the decoder's luma plane (no colour conversion at all), the
    lookup table that maps it onto ``cvtColor``'s BGR -> grey of the same frame, and its frame 0 (luma, read
    to fit the table); None when the decoder
    gives no plain luma plane or the map does not reproduce that grey closely.

    With OpenCV's FFmpeg backend, ``CAP_PROP_CONVERT_RGB=0`` returns a planar YUV frame's first plane: the
    luma Y' = 0.299 R' + 0.587 G' + 0.114 B' that ``cvtColor`` recomputes from the BGR the decoder would
    have built from it, in the video's range (limited 16-235 or full). A gain and offset fitted on frame 0
    absorb the range; skipping the YUV -> BGR -> grey round trip saves about a third of the decode time.
    """
    cv2 = _import_cv2()
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # "treated as 8UC1" is the point here
    try:
        cap = cv2.VideoCapture(str(video.path))
        if not cap.isOpened() or not cap.set(cv2.CAP_PROP_CONVERT_RGB, 0):
            cap.release()
            return None
        ok, luma = cap.read()
    finally:
        cv2.utils.logging.setLogLevel(level)
    h, w = video.first.shape[:2]
    if (
        not ok
        or luma is None
        or luma.dtype != np.uint8
        or luma.ndim != 2
        or luma.shape[0] < h
        or luma.shape[1] < w
    ):
        cap.release()
        return None
    y = luma[:h, :w].astype(np.float64).ravel()
    gray = cv2.cvtColor(video.first, cv2.COLOR_BGR2GRAY).astype(np.float64).ravel()
    if y.std() < 1.0:  # a flat frame says nothing about the range
        cap.release()
        return None
    gain, offset = np.polyfit(y, gray, 1)
    if gain <= 0:  # the map must be increasing (it is applied after max-pool and resize)
        cap.release()
        return None
    lut = np.clip(np.rint(gain * np.arange(256) + offset), 0, 255).astype(np.uint8)
    err = np.abs(lut[luma[:h, :w]].astype(np.float64).ravel() - gray)
    if err.mean() > LUMA_MEAN_TOLERANCE or err.max() > LUMA_MAX_TOLERANCE:
        cap.release()
        return None
    return cap, lut, luma


def _decode(video: _Opened, out: _Output, size: int, bar: Any, luma: bool = True) -> tuple[int, int]:
    """Decode one opened video into ``out``; returns (video frames read, dataset frames written).

    With ``luma``, frames come from the decoder's luma plane when :func:`_luma_capture` validates it for
    this video (``video.gray`` records which path was taken).
    """
    cv2 = _import_cv2()
    cap = video.capture
    h, w = video.first.shape[:2]
    pending: np.ndarray | None = video.first  # frame 0, decoded by _open
    lut: np.ndarray | None = None
    fast = _luma_capture(video) if luma else None
    if fast is not None:  # the luma capture has read frame 0 too: it takes over, frame 0 included
        cap.release()
        cap, lut, pending = fast
        video.capture = cap
    video.gray = "luma" if lut is not None else "bgr"
    level = cv2.utils.logging.getLogLevel()
    if lut is not None:  # OpenCV notes the planar format once, on the first read: that is the point here
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        read, written = _decode_frames(video, cap, out, size, bar, pending, lut, (h, w))
    finally:
        cv2.utils.logging.setLogLevel(level)
    _check_complete(video, read)
    return read, written


def _check_complete(video: _Opened, read: int) -> None:
    """CorruptVideoError when decoding stopped well before the end the container announces (a truncated
    file); a manifest ``end_frame`` before that end, or an unknown count, is no evidence."""
    announced = video.frame_count
    if announced <= 0:
        return
    end = announced if video.spec.end_frame is None else min(announced, video.spec.end_frame)
    frames, fraction = TRUNCATION_TOLERANCE
    slack = max(frames, int(np.ceil(fraction * announced)), video.spec.frame_skip)
    if read < end - slack:
        raise _corrupt_video(
            video.spec, video.path, f"its container announces {announced} frames but decoding stopped after {read}"
        )


def _decode_frames(
    video: _Opened,
    cap: Any,
    out: _Output,
    size: int,
    bar: Any,
    pending: np.ndarray | None,
    lut: np.ndarray | None,
    shape: tuple[int, int],
) -> tuple[int, int]:
    """The decode loop of :func:`_decode` (frames are BGR when ``lut`` is None, else luma planes)."""
    cv2 = _import_cv2()
    spec = video.spec
    h, w = shape
    x1, y1, x2, y2 = spec.clip_window or (0, 0, w, h)
    skip, start = spec.frame_skip, spec.start_frame
    frame: np.ndarray | None = None
    position = 0  # index of the next frame to come

    def advance(retrieve: bool) -> np.ndarray | bool | None:
        """The next frame (decoded and converted when ``retrieve``, else only grabbed); None at the end."""
        nonlocal position, frame, pending
        if pending is not None:
            got, pending = pending, None
            position += 1
            return got
        if retrieve:
            ok, got = cap.read(frame) if frame is not None else cap.read()
            if not ok:
                return None
            frame = got
        elif not cap.grab():
            return None
        position += 1
        return frame if retrieve else True

    while position < start:
        if advance(retrieve=False) is None:
            _check_complete(video, position)  # a truncated file says so, not that it is short
            raise ValueError(
                f"video {spec.video_id!r} ({video.path.name}) has only {position} frames, fewer than its "
                f"start frame {start}"
            )
    bar.update(start)
    end = spec.end_frame
    gray = np.empty((y2 - y1, x2 - x1), dtype=np.uint8)
    other = np.empty_like(gray)
    written = 0
    while end is None or position + skip <= end:
        for _ in range(skip - 2):
            if advance(retrieve=False) is None:
                return position, written
        last_two = 2 if skip >= 2 else 1
        done = False
        for j in range(last_two):
            got = advance(retrieve=True)
            if got is None:
                done = True
                break
            crop = got[y1:y2, x1:x2]  # a view
            if lut is None:
                cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY, dst=gray if j == 0 else other)
            elif j == 0 and last_two == 2:
                np.copyto(gray, crop)  # the next read reuses the frame buffer
            elif j == 1:
                cv2.max(gray, crop, dst=gray)  # commutes with the non-decreasing grey map
            else:
                gray = crop
        if done:
            return position, written
        if last_two == 2 and lut is None:
            cv2.max(gray, other, dst=gray)
        target = out.next()
        cv2.resize(gray, (size, size), dst=target, interpolation=cv2.INTER_AREA)
        if (
            lut is not None
        ):  # luma -> cvtColor's grey, on the 84 x 84 result (within a level of mapping first)
            cv2.LUT(target, lut, dst=target)
        written += 1
        bar.update(skip)
    return position, written


@dataclass
class IngestResult:
    """What :func:`ingest_videos` made: the dataset, the videos it used and those it skipped (id, reason)."""

    dataset: PassiveDataset
    videos: list[dict[str, Any]]
    skipped: list[tuple[str, str]]


def ingest_videos(
    manifest: str | os.PathLike | Sequence[VideoSpec],
    video_dir: str | os.PathLike,
    *,
    games: Sequence[str] | None = None,
    frame_stack: int = 4,
    size: int = 84,
    strict: bool = False,
    progress: bool = False,
    luma: bool = True,
) -> IngestResult:
    """Decode the manifest's videos into one PassiveDataset (see the module docstring).

    ``manifest`` is a manifest file or VideoSpecs; ``games`` keeps only those games' rows. A video that is
    missing, cannot be opened or has no frames is skipped and reported in ``skipped`` (``strict``: a
    VideoReadError instead); a clip window outside the frame or a video shorter than its start frame is
    always a ValueError. All videos are opened and checked before any is decoded. ``luma=False`` always
    converts the decoded BGR frames with ``cvtColor`` (see :func:`_luma_capture` for the default).
    """
    specs = list(read_manifest(manifest) if isinstance(manifest, str | os.PathLike) else manifest)
    if not all(isinstance(s, VideoSpec) for s in specs):
        raise TypeError("manifest must be a manifest file or a sequence of VideoSpec")
    if games is not None:
        known = sorted({s.game for s in specs})
        unknown = sorted(set(games) - set(known))
        if unknown:
            raise ValueError(f"games {unknown} are not in the manifest; its games: {known}")
        specs = [s for s in specs if s.game in set(games)]
    if not specs:
        raise ValueError("no videos to ingest")
    if isinstance(size, bool) or not isinstance(size, int) or size < 8:
        raise ValueError(f"size must be an integer >= 8, got {size!r}")
    video_dir = Path(video_dir)
    if not video_dir.is_dir():
        raise FileNotFoundError(f"video directory not found: {video_dir}")

    opened: list[_Opened] = []
    skipped: list[tuple[str, str]] = []
    try:
        for spec in specs:
            try:
                opened.append(_open(spec, video_dir))
            except VideoReadError as exc:
                if strict:
                    raise
                skipped.append((spec.video_id, str(exc)))
        if not opened:
            raise VideoReadError(f"no video could be read: {[reason for _, reason in skipped]}")
        expected = [
            (v.spec.end_frame if v.spec.end_frame is not None else max(v.frame_count, v.spec.start_frame))
            for v in opened
        ]
        estimate = sum(
            max(0, e - v.spec.start_frame) // v.spec.frame_skip + 1
            for e, v in zip(expected, opened, strict=True)
        )
        out = _Output(min(estimate, _MAX_INITIAL_FRAMES), size)  # grows when a video is longer than it says
        videos, lengths, names = [], [], []
        with tqdm(total=sum(expected), unit="frame", desc="videos", disable=not progress) as bar:
            for video in opened:
                bar.set_postfix_str(video.spec.video_id)
                read, written = _decode(video, out, size, bar, luma=luma)
                video.capture.release()
                if written == 0:
                    reason = (
                        f"video {video.spec.video_id!r} ({video.path.name}) gave no frame: {read} frames "
                        f"read, start {video.spec.start_frame}, frame skip {video.spec.frame_skip}"
                    )
                    if strict:
                        raise VideoReadError(reason)
                    skipped.append((video.spec.video_id, reason))
                    continue
                lengths.append(written)
                names.append(video.spec.name)
                videos.append(
                    {
                        **video.spec.to_dict(),
                        "file": video.path.name,
                        "frames_read": read,
                        "frames": written,
                        "gray": video.gray,
                    }
                )
    finally:
        for video in opened:
            video.capture.release()
    if not lengths:
        raise VideoReadError(f"no video gave any frame: {[reason for _, reason in skipped]}")

    frames = out.result()
    ends = np.zeros(len(frames), dtype=bool)
    ends[np.cumsum(lengths) - 1] = True
    unique = [n if names.count(n) == 1 else f"{n}#{i}" for i, n in enumerate(names)]
    sources = np.repeat(np.arange(len(lengths), dtype=np.int16), lengths)
    metadata = {
        "source": "videos",
        "size": size,
        "frame_stack": frame_stack,
        "videos": videos,
        "skipped": [{"video_id": v, "reason": r} for v, r in skipped],
    }
    dataset = PassiveDataset(
        frames, ends, sources=sources, source_names=unique, metadata=metadata, frame_stack=frame_stack
    )
    return IngestResult(dataset, videos, skipped)


def ingest_videos_to_npz(
    manifest: str | os.PathLike | Sequence[VideoSpec],
    video_dir: str | os.PathLike,
    out: str | os.PathLike,
    *,
    overwrite: bool = False,
    compress: bool = False,
    **kw: Any,
) -> dict[str, Any]:
    """:func:`ingest_videos` (``kw``: games, frame_stack, size, strict, progress), then write the dataset to
    the ``.npz`` file ``out`` atomically (nothing is left behind on failure); returns a JSON-able summary.

    The file loads back with ``PassiveDataset.from_npz`` (frame stacking, sources and metadata included);
    uncompressed (the default), its frames are memory-mapped.
    """
    out = Path(out)
    if out.suffix != ".npz":
        raise ValueError(f"the output must be a .npz file, got {out}")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists; pass --overwrite (overwrite=True) to replace it")
    result = ingest_videos(manifest, video_dir, **kw)
    ds = result.dataset
    ds.save_npz(out, compress=compress)
    return {
        "out": str(out),
        "videos": len(result.videos),
        "frames": len(ds),
        "transitions": len(ds.transition_indices),
        "observation_shape": list(ds.obs_shape),
        "bytes": ds.observations.nbytes,
        "skipped": [{"video_id": v, "reason": r} for v, r in result.skipped],
    }


__all__ = [
    "COLUMN_ALIASES",
    "FRAME_SKIPS",
    "MANIFEST_COLUMNS",
    "TRUNCATION_TOLERANCE",
    "VIDEO_EXTENSIONS",
    "CorruptVideoError",
    "IngestResult",
    "VideoReadError",
    "VideoSpec",
    "find_video",
    "ingest_videos",
    "ingest_videos_to_npz",
    "read_manifest",
    "specs_from_rows",
]
