"""Smoke run of scripts/bench_atari.py: tiny sizes, every figure present and sane (no timing asserted)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("ale_py")
pytest.importorskip("cv2")


def test_bench_atari_smoke(tmp_path, capsys) -> None:
    from scripts.bench_atari import FRAME_BYTES, main

    out = tmp_path / "bench.json"
    res = main(["--smoke", "--json", str(out)])
    saved = json.loads(out.read_text())
    for key in ("wrapper_ratio_vs_gymnasium", "video_ratio_vs_decode", "bytes_per_transition"):
        assert saved[key] == pytest.approx(res[key]) and res[key] > 0
    wrapper, video, memory = res["wrapper_steps_per_s"], res["video_seconds"], res["bytes_per_transition_by_dataset"]
    assert res["wrapper_ratio_vs_gymnasium"] == pytest.approx(wrapper["ours"] / wrapper["gymnasium"])
    assert res["video_ratio_vs_decode"] == pytest.approx(video["ingest_skip1"] / video["decode"])
    assert video["frames"] == 24 and set(res["video_ratio_vs_decode_by_frame_skip"]) == {1, 2, 4, "1_full_frame"}
    # each 84x84 frame is stored once: a little over one frame per transition, never four
    assert FRAME_BYTES < memory["video"] < 1.2 * FRAME_BYTES and FRAME_BYTES < memory["replay"] < 1.2 * FRAME_BYTES
    assert memory["replay_subsampled_10pct"] <= 5.2 * FRAME_BYTES  # at most k + 1 frames per sampled transition
    assert res["bytes_per_transition"] == max(memory["video"], memory["replay"])
    assert "wrapper steps/s" in capsys.readouterr().out
