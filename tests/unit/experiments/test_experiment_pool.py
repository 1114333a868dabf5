"""Pieces the experiments share: the process pool (job order kept, no worker outliving a killed parent) and
the probes' feature scaling."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from sb3_icvf.experiments.common import feature_scale, map_jobs, ridge_r2
from sb3_icvf.experiments.maze_probes import decode_probe

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.slow  # spawns processes or compiles: integration-sized, left to make test
def test_map_jobs_keeps_job_order_serial_and_spawned() -> None:
    jobs = [(2, 3), (3, 2), (5, 1)]
    assert map_jobs(pow, jobs, 1) == map_jobs(pow, jobs, 2) == [8, 9, 5]


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie, dead but not yet reaped, counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return "\nState:\tZ" not in Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False


@pytest.mark.slow  # spawns processes or compiles: integration-sized, left to make test
def test_workers_end_when_the_parent_is_killed(tmp_path: Path) -> None:
    (tmp_path / "slowjob.py").write_text(textwrap.dedent("""
        import os, time
        from pathlib import Path

        def job(path):
            Path(path).write_text(str(os.getpid()))
            time.sleep(120)
    """))
    pids = [tmp_path / "a.pid", tmp_path / "b.pid"]
    parent = textwrap.dedent(f"""
        import slowjob
        from sb3_icvf.experiments.common import map_jobs
        if __name__ == "__main__":
            map_jobs(slowjob.job, [({str(pids[0])!r},), ({str(pids[1])!r},)], 2)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    proc = subprocess.Popen([sys.executable, "-c", parent], env=env, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60
        while not all(p.exists() and p.read_text() for p in pids):
            assert proc.poll() is None, "the parent exited before its workers started"
            assert time.monotonic() < deadline, "the workers did not start within 60 s"
            time.sleep(0.2)
        workers = [int(p.read_text()) for p in pids]
        assert all(_alive(w) for w in workers)
        proc.send_signal(signal.SIGKILL)  # no cleanup runs in the parent
        proc.wait(timeout=10)
        deadline = time.monotonic() + 15
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers), "a pool worker outlived its killed parent"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_feature_scale_floors_dead_units() -> None:
    rng = np.random.default_rng(0)
    train = np.c_[rng.normal(size=(500, 3)), np.zeros(500), 1e-5 * rng.normal(size=500)]
    mu, sd = feature_scale(train)
    assert np.allclose(mu, train.mean(0)) and np.allclose(sd[:3], train[:, :3].std(0))
    assert np.all(sd[3:] >= 0.01 * np.median(train.std(0)))  # dead and near-dead units: floored, not 1e-6
    with pytest.raises(ValueError, match="rows >= 2"):
        feature_scale(np.zeros(5))


def test_probes_survive_a_unit_dead_on_the_training_rows() -> None:
    """A ReLU unit at 0 on every training row and active on one held-out row must not wreck the probes."""
    rng = np.random.default_rng(0)
    n = 2000
    live = rng.normal(size=(n, 4))
    test = np.arange(n) % 5 == 0
    dead = np.zeros((n, 1))
    dead[np.flatnonzero(test)[0]] = 0.08
    feats = np.c_[live, dead].astype(np.float32)
    obs = np.c_[live[:, :2] @ rng.normal(size=(2, 2)), rng.normal(size=(n, 2))].astype(np.float32)
    err = decode_probe(feats, obs, test, "point", steps=400)
    assert err["decode_xy_rel_error"] < 0.5, err
    assert ridge_r2(feats, {"y": obs[:, :2]}, test)["y"] > 0.9
