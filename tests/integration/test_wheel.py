"""The wheel a user installs: ``python -m build`` (offline), ``twine check``, then the installed wheel alone,
from a folder outside the repository: ``sb3-icvf --help``, a tiny pre-training, the zoo's IQL help and its
packaged default configs.

The wheel goes into a scratch venv (``venv --without-pip``, pip run from outside with ``--python``); a
``.pth`` line adds this environment's site-packages for the dependencies. A ``.pth`` line only extends
the module search path, so the ``.pth`` hooks there (the editable install's finder) do not run, and the
scratch site-packages comes first: the project resolves from the wheel, which the test asserts.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

from sb3_icvf.data import PassiveDataset

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "CITATION.cff", "sb3_icvf", "envs")
ZOO_CONFIGS = ("cql_qrdqn.yml", "icvf.yml", "iql.yml")


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 120) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def _clean_env() -> dict[str, str]:
    """The environment without anything that puts the repository on the module search path."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(PYTHONNOUSERSITE="1", PYTHONDONTWRITEBYTECODE="1", PIP_DISABLE_PIP_VERSION_CHECK="1",
               MPLBACKEND="Agg", SB3_ICVF_DATA="")
    return env


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """sdist and wheel built offline from a copy of the sources (no build/ or egg-info in the checkout)."""
    pytest.importorskip("build")
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(ROOT / name, src / name)
    dist = root / "dist"
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(src)], root, _clean_env())
    (wheel,) = dist.glob("sb3_icvf-*.whl")
    (sdist,) = dist.glob("sb3_icvf-*.tar.gz")
    return {"root": root, "wheel": wheel, "sdist": sdist}


@pytest.fixture(scope="module")
def installed(built) -> dict[str, Path]:
    """The wheel installed into a scratch venv, dependencies from this environment's site-packages."""
    root = built["root"]
    venv = root / "venv"
    env = _clean_env()
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], root, env)
    python = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
          "--no-compile", str(built["wheel"])], root, env)
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                     root, env).stdout.strip())
    deps = dict.fromkeys(sysconfig.get_path(k) for k in ("purelib", "platlib"))
    (site / "_sb3_icvf_test_deps.pth").write_text("".join(f"{p}\n" for p in deps))
    work = root / "work"  # the user's folder, outside the repository
    work.mkdir()
    return {"venv": venv, "python": python, "bin": venv / "bin", "site": site, "work": work, "env": env}


def test_the_wheel_holds_the_packages_and_their_data(built):
    names = set(zipfile.ZipFile(built["wheel"]).namelist())
    for name in ("sb3_icvf/__init__.py", "sb3_icvf/py.typed", "sb3_icvf/cli.py", "sb3_icvf/zoo/__main__.py",
                 "envs/__init__.py", "envs/maze/assets/ant_controller.pt",
                 *(f"sb3_icvf/zoo/configs/{c}" for c in ZOO_CONFIGS)):
        assert name in names, f"{name} is not in {built['wheel'].name}"
    assert {n.split("/")[0] for n in names} == {"sb3_icvf", "envs", "sb3_icvf-0.1.0.dist-info"}
    assert "sb3_icvf-0.1.0.dist-info/licenses/LICENSE" in names
    entry_points = zipfile.ZipFile(built["wheel"]).read("sb3_icvf-0.1.0.dist-info/entry_points.txt").decode()
    assert "sb3-icvf = sb3_icvf.cli:main" in entry_points


def test_twine_check_passes(built):
    pytest.importorskip("twine")
    proc = _run([sys.executable, "-m", "twine", "check", "--strict", str(built["wheel"]), str(built["sdist"])],
                built["root"], _clean_env())
    assert proc.stdout.count("PASSED") == 2, proc.stdout


def test_the_installed_wheel_works_outside_the_repository(installed):
    python, work, env, scratch = installed["python"], installed["work"], installed["env"], installed["venv"]
    where = json.loads(_run([str(python), "-c", (
        "import importlib.util, json, sys, sb3_icvf; from sb3_icvf.zoo.cli import default_conf; "
        "print(json.dumps({'sb3_icvf': sb3_icvf.__file__, 'envs': importlib.util.find_spec('envs').origin, "
        "'conf': [default_conf(a) for a in ('iql', 'cql_qrdqn', 'icvf')], 'finders': [repr(f) for f in sys.meta_path]}))"
    )], work, env).stdout.strip().splitlines()[-1])
    assert not any("editable" in f.lower() for f in where["finders"]), where["finders"]
    for path in [where["sb3_icvf"], where["envs"], *where["conf"]]:
        assert Path(path).resolve().is_relative_to(scratch.resolve()), f"{path} is not from the wheel"
        assert not Path(path).resolve().is_relative_to(ROOT), path

    cli = str(installed["bin"] / "sb3-icvf")  # the wheel's console script
    assert "pretrain" in _run([cli, "--help"], work, env).stdout

    obs = np.random.default_rng(0).standard_normal((200, 5)).astype(np.float32)
    PassiveDataset.from_arrays(obs, np.arange(200) % 50 == 49).save_npz(work / "data.npz")
    out = _run([cli, "pretrain", "--data", "data.npz", "--out", "icvf.pt", "--steps", "3", "--log-interval", "0",
                "--set", "hidden_dims=[16,8]", "--set", "batch_size=32", "--set", "ensemble_size=1"], work, env)
    assert json.loads(out.stdout.strip().splitlines()[-1])["steps"] == 3
    assert (work / "icvf.pt").is_file()


def test_the_zoo_runs_from_the_installed_wheel(installed):
    pytest.importorskip("rl_zoo3")
    python, work, env = installed["python"], installed["work"], installed["env"]
    help_text = _run([str(python), "-m", "sb3_icvf.zoo", "train", "--algo", "iql", "--help"], work, env).stdout
    assert "--algo" in help_text and "iql" in help_text
    args = json.loads(_run([str(python), "-c", (
        "import json; from sb3_icvf.zoo.cli import prepare_train; "
        "print(json.dumps(prepare_train(['--algo', 'iql', '--env', 'Pendulum-v1'])))"
    )], work, env).stdout.strip().splitlines()[-1])
    assert args[-2] == "-conf" and Path(args[-1]).resolve() == (installed["site"] / "sb3_icvf/zoo/configs/iql.yml").resolve()
