"""Every code block of README.md and docs/guide/*.md runs, at tiny sizes.

One test per page. Its blocks run in document order in one temporary folder (so a page's first blocks can
make the data its later ones read), each in a subprocess with one torch thread:

- ```python blocks run as written, except that every integer written with an underscore separator
  (``2_000``, ``250_000``) is a size and becomes 64;
- ```bash / ```console blocks: each command line whose program is ``sb3-icvf``, ``python -m sb3_icvf...`` or
  ``make`` runs (with the same size rule), other lines (``git clone``, ``pip install``, ``cd``) are the
  installation this environment already has and are not run; a command listed in ``SKIPPED`` is not run, for
  the reason given there; a ``sb3-icvf`` subcommand the installed command line does not have yet is skipped,
  named in the skip message.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs" / "guide").glob("*.md"))]
FENCE = re.compile(r"^```(python|bash|console)[^\n]*\n(.*?)^```", re.S | re.M)
SIZE = re.compile(r"\b\d{1,3}(?:_\d{3})+\b")
BIN = Path(sys.executable).parent

# command prefix -> why the test does not run it
SKIPPED = {
    "make demo": "minutes; tests/integration/test_embodiment_swap.py runs the same smoke config",
    "make test": "the test suite itself",
    "make test-fast": "the unit tests, which make test runs anyway",
    "make docs": "tests/integration/test_docs.py builds the docs",
    "make bench": "minutes of timing; tests/integration/test_scripts.py runs the bench at tiny sizes",
    "make gridworld": "minutes; the gridworld experiment's tests run it at tiny sizes",
    "make lint": "ruff is not a documentation check",
    "sb3-icvf experiment run embodiment_swap": "1-2 minutes even at smoke size; "
                                               "tests/integration/test_embodiment_swap.py runs the smoke config",
    "sb3-icvf experiment run maze": "minutes; tests/integration/test_maze_experiment.py runs the smoke config",
    "sb3-icvf experiment run atari": "minutes; tests/integration/test_atari_experiment.py runs the smoke config",
    "torchrun": "several processes; tests/integration/test_distributed.py runs distributed pre-training",
}


def _blocks(page: Path) -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(page.read_text())]


def _commands(script: str) -> list[str]:
    joined = re.sub(r"\\\n\s*", " ", script)
    out = []
    for line in joined.splitlines():
        line = line.strip()
        if line.startswith("$ "):
            line = line[2:]
        if line and not line.startswith("#"):
            out.append(line)
    return out


def _live_subcommands() -> set[str]:
    text = subprocess.run([str(BIN / "sb3-icvf"), "--help"], capture_output=True, text=True, check=True).stdout
    # argparse's list of commands (four spaces, the name), or its usage line's {a,b,...}
    names = set(re.findall(r"^ {4}(\w[\w-]*)(?=\s|$)", text, re.M))
    match = re.search(r"\{([\w,-]+)\}", text)
    return names | (set(match.group(1).split(",")) if match else set())


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    return env


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_page_code_blocks_run(page: Path, tmp_path: Path) -> None:
    blocks = _blocks(page)
    if not blocks:
        pytest.skip(f"{page.name} has no code blocks")
    live = _live_subcommands()
    skipped: list[str] = []
    for i, (lang, code) in enumerate(blocks):
        code = SIZE.sub("64", code)
        if lang == "python":
            src = tmp_path / f"block_{i}.py"
            src.write_text("import torch\ntorch.set_num_threads(1)\n" + code)
            result = subprocess.run([sys.executable, str(src)], cwd=tmp_path, env=_env(), capture_output=True,
                                    text=True, timeout=300)
            assert result.returncode == 0, f"{page.name} python block {i}:\n{code}\n{result.stderr[-3000:]}"
            continue
        for command in _commands(code):
            words = shlex.split(command.split(" #")[0])
            runnable = (words[0] in ("sb3-icvf", "make", "torchrun")
                        or (words[0] in ("python", "python3") and words[1:2] == ["-m"] and len(words) > 2
                            and words[2].startswith("sb3_icvf")))
            if not runnable:
                continue  # installation lines (git clone, pip install, cd), which this environment has
            reason = next((why for prefix, why in SKIPPED.items() if command.startswith(prefix)), None)
            if reason is None and words[0] == "sb3-icvf" and len(words) > 1 and words[1] not in live:
                reason = f"not yet live: `sb3-icvf {words[1]}` is not a subcommand of the installed command line"
            if reason is not None:
                skipped.append(f"{command!r}: {reason}")
                continue
            if words[0] in ("python", "python3"):
                words[0] = sys.executable
            elif words[0] == "sb3-icvf":
                words[0] = str(BIN / "sb3-icvf")
            result = subprocess.run(words, cwd=tmp_path if words[0] != "make" else ROOT, env=_env(),
                                    capture_output=True, text=True, timeout=300)
            assert result.returncode == 0, f"{page.name}: {command}\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}"
    if skipped:
        print(f"{page.name}: not run:\n  " + "\n  ".join(skipped))
