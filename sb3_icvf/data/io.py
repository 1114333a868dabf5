"""Readers and writers behind the passive and offline datasets: npz and local Minari.

npz writes are atomic (temporary file in the target directory, then ``os.replace``); uncompressed npz
members can be memory-mapped. Minari is imported lazily so the package works without it. A file that
exists but cannot be read (truncated, corrupt, another format) raises :class:`~sb3_icvf.errors.CorruptFileError`
naming it, never the reader's own exception (``zipfile.BadZipFile``, h5py's ``OSError``, ...).
"""

from __future__ import annotations

import contextlib
import inspect
import json
import os
import secrets
import shutil
import struct
import warnings
import zipfile
import zlib
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from gymnasium import spaces

from sb3_icvf.errors import CorruptFileError

_ZIP_LOCAL_HEADER = b"PK\x03\x04"
_ZIP_LOCAL_HEADER_SIZE = 30
#: Key of the extra metadata that :func:`write_minari_dataset` adds to a Minari dataset's metadata.
MINARI_EXTRA_KEY = "sb3_icvf_metadata"
_MINARI_WRITE_KEYS = (
    "algorithm_name",
    "author",
    "author_email",
    "code_permalink",
    "description",
    "requirements",
    "eval_env",
    "ref_min_score",
    "ref_max_score",
)


# ----------------------------------------------------------------------------------------------- npz


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[IO[bytes]]:
    """Open a temporary file beside ``path`` for binary writing; move it onto ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "xb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON (results and configs of scripts and experiments)."""
    with atomic_write(path) as f:
        f.write((json.dumps(obj, indent=2) + "\n").encode())
    return Path(path)


def save_npz(path: str | os.PathLike, arrays: Mapping[str, np.ndarray], *, compress: bool = False) -> None:
    """Atomically write ``arrays`` to the npz file ``path`` (exactly that name: no ``.npz`` appended)."""
    saver = np.savez_compressed if compress else np.savez
    with atomic_write(path) as f:
        saver(f, **arrays)


def _check_file(path: str | os.PathLike) -> Path:
    """Return ``path`` as a Path, raising FileNotFoundError naming it when it is not a file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    return path


_NPZ = "npz file"
#: What numpy and zipfile raise on a truncated or corrupt npz (numpy's format parser also raises ValueError).
_NPZ_READ_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, struct.error)


@contextlib.contextmanager
def _npz_errors(path: Path) -> Iterator[None]:
    """Turn what reading a truncated or corrupt npz raises into a CorruptFileError naming ``path``."""
    try:
        yield
    except CorruptFileError:
        raise
    except _NPZ_READ_ERRORS as exc:
        raise CorruptFileError.from_exception(path, _NPZ, exc) from exc
    except ValueError as exc:
        if "Object arrays cannot be loaded" in str(exc):  # intact, but holds Python objects
            raise ValueError(f"{path} holds object arrays, which are never loaded (allow_pickle=False)") from exc
        raise CorruptFileError.from_exception(path, _NPZ, exc) from exc


def _open_npz(path: str | os.PathLike) -> Any:
    """``np.load`` of an npz archive (an ``NpzFile``), CorruptFileError when ``path`` is not a readable one."""
    path = _check_file(path)
    with _npz_errors(path):
        npz = np.load(path, allow_pickle=False)
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise CorruptFileError(path, _NPZ, "it holds a single .npy array, not an npz archive")
    return npz


def npz_keys(path: str | os.PathLike) -> list[str]:
    """Names of the arrays in an npz file, without reading them."""
    with _open_npz(path) as npz:
        return list(npz.files)


def npz_memmap(path: str | os.PathLike, key: str) -> np.memmap | None:
    """Memory-map array ``key`` of an npz file, or None when it cannot be (compressed member, object or empty).

    ``np.load(mmap_mode=...)`` ignores npz archives, so this finds the ``.npy`` member's data offset
    in the zip (its local header) and maps the file at that offset.
    """
    path = _check_file(path)
    with _npz_errors(path), zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        member = f"{key}.npy" if f"{key}.npy" in names else key
        if member not in names:
            raise KeyError(f"{path} has no array {key!r}; keys present: {npz_keys(path)}")
        info = zf.getinfo(member)
    if info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 0x1:  # compressed or encrypted
        return None
    with _npz_errors(path), open(path, "rb") as f:
        f.seek(info.header_offset)
        header = f.read(_ZIP_LOCAL_HEADER_SIZE)
        if header[:4] != _ZIP_LOCAL_HEADER:
            raise CorruptFileError(path, _NPZ, f"bad zip local header for {member!r}")
        name_len, extra_len = struct.unpack("<HH", header[26:30])
        f.seek(info.header_offset + _ZIP_LOCAL_HEADER_SIZE + name_len + extra_len)
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            return None
        offset = f.tell()
    if dtype.hasobject or int(np.prod(shape)) == 0:
        return None
    member_end = info.header_offset + _ZIP_LOCAL_HEADER_SIZE + name_len + extra_len + info.file_size
    if offset + int(np.prod(shape)) * dtype.itemsize > member_end:
        raise CorruptFileError(path, _NPZ, f"member {member!r} is shorter than its array header says")
    with _npz_errors(path):
        return np.memmap(path, dtype=dtype, mode="r", shape=shape, order="F" if fortran else "C", offset=offset)


def read_npz(
    path: str | os.PathLike, keys: Iterable[str] | None = None, *, mmap_keys: Collection[str] = ()
) -> dict[str, np.ndarray]:
    """Read ``keys`` (default: all) of an npz file; those in ``mmap_keys`` are memory-mapped when stored uncompressed.

    Compressed members are always loaded into memory. A missing key raises KeyError listing the keys present.
    """
    path = _check_file(path)
    out: dict[str, np.ndarray] = {}
    with _open_npz(path) as npz:
        present = list(npz.files)
        for key in present if keys is None else keys:
            if key not in present:
                raise KeyError(f"{path} has no array {key!r}; keys present: {present}")
            mapped = npz_memmap(path, key) if key in mmap_keys else None
            if mapped is None:
                with _npz_errors(path):
                    mapped = npz[key]
            out[key] = mapped
    return out


def json_default(obj: Any) -> Any:
    """JSON fallback for metadata: sets become sorted lists, numpy values plain Python, the rest ``str``."""
    if isinstance(obj, set | frozenset):
        return sorted(obj, key=str)
    if isinstance(obj, np.generic | np.ndarray):
        return obj.tolist()
    return str(obj)


# -------------------------------------------------------------------------------------------- Minari


def _import_minari() -> Any:
    """Import minari or explain how to install it."""
    try:
        import minari
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            'Minari support needs the optional dependencies: pip install "sb3-icvf[minari]"'
        ) from e
    return minari


def _local_minari_ids() -> list[str]:
    """Ids of the local Minari datasets (empty when they cannot be listed)."""
    minari = _import_minari()
    try:
        return sorted(minari.list_local_datasets())
    except Exception:  # a broken dataset directory must not hide the original error
        return []


def open_minari(dataset_id_or_path: str | os.PathLike) -> Any:
    """Open a local Minari dataset from its id (under ``MINARI_DATASETS_PATH``) or its directory."""
    minari = _import_minari()
    from minari.storage.datasets_root_dir import get_dataset_path

    candidate = Path(dataset_id_or_path)
    for data_path in (candidate / "data", candidate):
        if (data_path / "metadata.json").is_file():
            with minari_errors(data_path):
                return minari.MinariDataset(data_path)
    if isinstance(dataset_id_or_path, os.PathLike):
        raise FileNotFoundError(f"no Minari dataset directory at {candidate} (expected data/metadata.json)")
    dataset_id = str(dataset_id_or_path)
    try:
        with minari_errors(Path(get_dataset_path(dataset_id)) / "data"):
            return minari.load_dataset(dataset_id)
    except FileNotFoundError as e:
        raise FileNotFoundError(
            f"unknown Minari dataset {dataset_id!r}: not a dataset directory and not found under "
            f"{get_dataset_path()} (set MINARI_DATASETS_PATH); local datasets: {_local_minari_ids()}"
        ) from e


_MINARI = "Minari dataset file"


def _minari_culprit(data_path: Path, exc: BaseException) -> Path:
    """The file of a Minari dataset that ``exc`` most likely came from: its metadata or its data file."""
    if isinstance(exc, json.JSONDecodeError):
        return data_path / "metadata.json"
    data_files = sorted(p for p in data_path.glob("*") if p.is_file() and p.name != "metadata.json")
    return data_files[0] if len(data_files) == 1 else data_path


@contextlib.contextmanager
def minari_errors(data_path: str | os.PathLike) -> Iterator[None]:
    """Turn what Minari (h5py, pyarrow, json) raises on a truncated or corrupt dataset into a
    CorruptFileError naming the file; a missing dataset stays a FileNotFoundError."""
    try:
        yield
    except (CorruptFileError, FileNotFoundError):
        raise
    except (OSError, ValueError, KeyError, EOFError) as exc:
        if not Path(data_path).is_dir():  # no dataset there: nothing is corrupt (e.g. a malformed id)
            raise
        raise CorruptFileError.from_exception(_minari_culprit(Path(data_path), exc), _MINARI, exc) from exc


def minari_episodes(dataset: Any) -> Iterator[Any]:
    """``dataset.iterate_episodes()``, a truncated or corrupt data file raising CorruptFileError naming it."""
    data_path = Path(getattr(dataset.storage, "data_path", "."))
    episodes = iter(dataset.iterate_episodes())
    while True:
        with minari_errors(data_path):
            episode = next(episodes, None)
        if episode is None:
            return
        yield episode


def _minari_summary(dataset: Any) -> dict[str, Any]:
    """JSON-friendly description of a Minari dataset for PassiveDataset.metadata."""
    raw = dataset.storage.metadata
    keep = (
        "dataset_id",
        "minari_version",
        "algorithm_name",
        "author",
        "author_email",
        "code_permalink",
        "description",
        "data_format",
        "total_episodes",
        "total_steps",
    )
    info = {k: raw[k] for k in keep if k in raw}
    for k in ("author", "author_email"):
        if k in info:
            info[k] = sorted(info[k])
    spec = dataset.env_spec
    extra = raw.get(MINARI_EXTRA_KEY)
    return {
        **(extra if isinstance(extra, dict) else {}),
        "source": "minari",
        "minari_dataset_id": dataset.id,
        "env_spec_id": spec.id if spec is not None else None,
        "minari": info,
    }


def read_minari(
    dataset_id_or_path: str | os.PathLike, *, obs_key: str | None = None
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Concatenate the T + 1 observations of every episode of a local Minari dataset.

    Returns ``(observations, episode_ends, metadata)`` with ``episode_ends`` True at each episode's last
    observation. Dict observations need ``obs_key``. float64 observations are stored as float32 on the fly.
    """
    obs, ends, _, meta = _read_minari(dataset_id_or_path, obs_key=obs_key, with_steps=False)
    return obs, ends, meta


def read_minari_steps(
    dataset_id_or_path: str | os.PathLike, *, obs_key: str | None = None
) -> tuple[np.ndarray, np.ndarray, dict[str, Any], dict[str, Any]]:
    """Like :func:`read_minari`, plus the T steps of every episode, concatenated in the same order.

    Returns ``(observations, episode_ends, steps, metadata)``; ``steps`` maps ``actions``, ``rewards``,
    ``terminations``, ``truncations`` (``total_steps`` rows each) and ``action_space``. Only Box and
    Discrete action spaces are supported.
    """
    return _read_minari(dataset_id_or_path, obs_key=obs_key, with_steps=True)


_MINARI_STEP_KEYS = ("actions", "rewards", "terminations", "truncations")


def _read_minari(
    dataset_id_or_path: str | os.PathLike, *, obs_key: str | None, with_steps: bool
) -> tuple[np.ndarray, np.ndarray, dict[str, Any], dict[str, Any]]:
    """Shared reader of :func:`read_minari` and :func:`read_minari_steps` (one pass over the episodes)."""
    dataset = open_minari(dataset_id_or_path)
    space = dataset.observation_space
    if isinstance(space, spaces.Dict):
        keys: list[str] | None = list(space.spaces)
    elif isinstance(space, spaces.Box):
        keys = None
    else:
        raise TypeError(
            f"Minari dataset {dataset.id!r} has {type(space).__name__} observations; only Box and Dict are supported"
        )
    if keys is not None and obs_key is None:
        raise ValueError(f"Minari dataset {dataset.id!r} has dict observations: pass obs_key, one of {keys}")
    if keys is not None and obs_key not in keys:
        raise KeyError(f"obs_key {obs_key!r} is not an observation key of {dataset.id!r}; keys: {keys}")
    if keys is None and obs_key is not None:
        raise ValueError(
            f"obs_key={obs_key!r} given but Minari dataset {dataset.id!r} has non-dict observations"
        )
    action_space = dataset.action_space
    if with_steps and not isinstance(action_space, spaces.Box | spaces.Discrete):
        raise TypeError(
            f"Minari dataset {dataset.id!r} has {type(action_space).__name__} actions; only Box and "
            "Discrete are supported"
        )

    total = dataset.total_steps + dataset.total_episodes
    if dataset.total_episodes == 0:
        raise ValueError(f"Minari dataset {dataset.id!r} has no episodes")
    out: np.ndarray | None = None
    ends = np.zeros(total, dtype=bool)
    steps: dict[str, Any] = {}
    if with_steps:
        n_steps = dataset.total_steps
        act_dtype = np.int64 if isinstance(action_space, spaces.Discrete) else np.float32
        steps = {
            "actions": np.empty((n_steps, *action_space.shape), dtype=act_dtype),
            "rewards": np.empty(n_steps, dtype=np.float32),
            "terminations": np.empty(n_steps, dtype=bool),
            "truncations": np.empty(n_steps, dtype=bool),
        }
    row = step = 0
    for episode in minari_episodes(dataset):
        obs = episode.observations[obs_key] if keys is not None else episode.observations
        obs = np.asarray(obs)
        if len(obs) != len(episode.rewards) + 1:
            raise ValueError(
                f"episode {episode.id} of {dataset.id!r} has {len(obs)} observations for "
                f"{len(episode.rewards)} steps (expected steps + 1)"
            )
        if out is None:
            dtype = np.float32 if obs.dtype == np.float64 else obs.dtype
            out = np.empty((total, *obs.shape[1:]), dtype=dtype)
        if row + len(obs) > total:
            raise ValueError(
                f"Minari dataset {dataset.id!r} holds more steps than its metadata says ({total} rows)"
            )
        out[row : row + len(obs)] = obs
        if with_steps:
            for key in _MINARI_STEP_KEYS:
                steps[key][step : step + len(obs) - 1] = np.asarray(getattr(episode, key))
        row += len(obs)
        step += len(obs) - 1
        ends[row - 1] = True
    if out is None or row != total:
        raise ValueError(f"Minari dataset {dataset.id!r} holds {row} rows but its metadata says {total}")
    if with_steps:
        steps["action_space"] = action_space
    meta = _minari_summary(dataset)
    if obs_key is not None:
        meta["obs_key"] = obs_key
    return out, ends, steps, meta


def write_minari_dataset(
    dataset_id: str,
    episodes: Sequence[Mapping[str, Any]],
    env_or_spaces: Any,
    metadata: Mapping[str, Any] | None = None,
    *,
    data_format: str = "hdf5",
    jpeg_encoding: bool = False,
    extra_metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write whole episodes as a local Minari dataset (under ``MINARI_DATASETS_PATH``); return its directory.

    Each episode maps ``observations`` (T + 1 rows, or a dict of such arrays), ``actions``, ``rewards``,
    ``terminations``, ``truncations`` (T rows) and optionally ``infos``/``seed``/``options``.
    ``env_or_spaces`` is an env id, ``gym.Env``, ``EnvSpec`` or an ``(observation_space, action_space)``
    pair. ``metadata`` holds ``create_dataset_from_buffers`` keywords (author, algorithm_name, ...).
    Images are stored losslessly unless ``jpeg_encoding``. No JAX needed; a failed write is removed.
    ``extra_metadata`` (any JSON-friendly mapping, e.g. how the data was collected) is kept in the dataset's
    metadata under ``"sb3_icvf_metadata"`` and merged into the readers' ``metadata``.
    """
    minari = _import_minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.storage.datasets_root_dir import get_dataset_path

    metadata = dict(metadata or {})
    unknown = set(metadata) - set(_MINARI_WRITE_KEYS)
    if unknown:
        raise ValueError(
            f"unknown Minari metadata keys {sorted(unknown)}; allowed: {list(_MINARI_WRITE_KEYS)}"
        )
    if not episodes:
        raise ValueError("write_minari_dataset needs at least one episode")

    buffers = []
    for i, ep in enumerate(episodes):
        missing = {"observations", "actions", "rewards", "terminations", "truncations"} - set(ep)
        if missing:
            raise KeyError(f"episode {i} lacks {sorted(missing)}")
        obs = ep["observations"]
        n_obs = len(next(iter(obs.values()))) if isinstance(obs, Mapping) else len(obs)
        steps = len(ep["rewards"])
        lengths = {k: len(ep[k]) for k in ("terminations", "truncations")}
        if isinstance(ep["actions"], np.ndarray | list):
            lengths["actions"] = len(ep["actions"])
        if n_obs != steps + 1 or any(n != steps for n in lengths.values()):
            raise ValueError(
                f"episode {i}: need T + 1 observations and T of each other field; "
                f"got {n_obs} observations, {steps} rewards, {lengths}"
            )
        buffers.append(
            EpisodeBuffer(
                id=i,
                seed=ep.get("seed"),
                options=ep.get("options"),
                observations=dict(obs) if isinstance(obs, Mapping) else np.asarray(obs),
                actions=ep["actions"] if isinstance(ep["actions"], Mapping) else np.asarray(ep["actions"]),
                rewards=np.asarray(ep["rewards"], dtype=np.float64),
                terminations=np.asarray(ep["terminations"], dtype=bool),
                truncations=np.asarray(ep["truncations"], dtype=bool),
                infos=ep.get("infos"),
            )
        )

    kwargs: dict[str, Any] = dict(metadata, data_format=data_format)
    if isinstance(env_or_spaces, tuple):
        kwargs["observation_space"], kwargs["action_space"] = env_or_spaces
    else:
        kwargs["env"] = env_or_spaces
    if "jpeg_encoding" in inspect.signature(minari.create_dataset_from_buffers).parameters:
        kwargs["jpeg_encoding"] = jpeg_encoding
    elif jpeg_encoding:
        raise ValueError("this Minari version has no jpeg_encoding option")

    root = Path(get_dataset_path(dataset_id))
    if root.exists():
        raise FileExistsError(f"a Minari dataset {dataset_id!r} already exists at {root}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # minari warns about every unset metadata field
            dataset = minari.create_dataset_from_buffers(dataset_id, buffers, **kwargs)
        if extra_metadata:
            extra = json.loads(dumps_metadata(extra_metadata))
            dataset.storage.update_metadata({MINARI_EXTRA_KEY: extra})
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)
        raise
    return root


def dumps_metadata(metadata: Mapping[str, Any]) -> str:
    """Serialise dataset metadata to JSON (see :func:`json_default`)."""
    return json.dumps(dict(metadata), default=json_default)


def loads_metadata(text: str) -> dict[str, Any]:
    """Parse metadata written by :func:`dumps_metadata` (an empty string gives an empty dict)."""
    return dict(json.loads(text)) if text else {}


__all__ = [
    "MINARI_EXTRA_KEY",
    "atomic_write",
    "dumps_metadata",
    "json_default",
    "loads_metadata",
    "minari_episodes",
    "minari_errors",
    "npz_keys",
    "npz_memmap",
    "open_minari",
    "read_minari",
    "read_minari_steps",
    "read_npz",
    "save_npz",
    "write_json",
    "write_minari_dataset",
]
