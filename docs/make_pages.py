"""Write the documentation's generated pages from the experiments' result folders (no number typed by hand).

Run from the repository root: ``python docs/make_pages.py`` (``--check``: write nothing, exit 1 when a generated
file is out of date; a test runs it). It writes

- ``docs/experiments/<page>.md``, one page per experiment, from the hand-written prose in
  ``docs/experiments/_prose/<page>.md`` and the files under ``docs/results/<folder>/`` (``summary.json``,
  ``table.md``, ``README.md``, PNGs), through the directives below;
- ``docs/experiments/index.md`` and the README's results table (between ``<!-- results:start -->`` and
  ``<!-- results:end -->``), one row per experiment, from the same ``summary.json`` files;
- ``docs/api/*.md``, the API reference pages (``automodule`` per public module, plus ``py:data`` entries for
  the public constants that autodoc cannot see).

Directives in the prose, each ``{{kind:argument}}``:

- ``{{table:FOLDER}}``: ``docs/results/FOLDER/table.md`` as it is;
- ``{{file:FOLDER/NAME.md}}``: any Markdown file of a folder (e.g. ``probes.md``);
- ``{{readme:FOLDER}}``: the folder's ``README.md``, its headings moved below the page's;
- ``{{figure:FOLDER/NAME.png}}``: the image;
- ``{{pm:FOLDER:TASK/ARM}}`` (optionally ``:FMT``): ``mean +- std`` from the folder's ``summary.json``;
- ``{{v:FOLDER/FILE.json:KEY}}`` (optionally ``:FMT``): one number of a JSON file (``KEY`` as written, or a
  ``/``-separated path into nested objects, list items by index; a step of the path may itself hold ``/``, e.g.
  ``results/run/icvf.pt/feature_spread``, the longest key that matches taken first);
- ``{{csv:FOLDER/FILE.csv:FILTER:COLUMN}}`` (optionally ``:FMT``): one cell of a CSV file, ``COLUMN`` of the one
  row that ``FILTER`` selects: ``name=value`` conditions joined by ``,`` (e.g. ``seed=1,arm=none,step=last``), a
  value ``last`` keeping the row with the largest number in that column among those the other conditions match;
  no row or more than one is an error;
- ``FMT`` (``pm``, ``v``, ``csv``; default ``.3f``) is a Python format spec, optionally followed by ``/N`` to divide
  the number by ``N`` first (``.0f/60``: seconds as minutes); an ``e`` or ``E`` spec writes the exponent without
  its leading zeros (``.1e``: ``5.5e-4``, not ``5.5e-04``);
- ``{{subtables:FOLDER}}``: the ``table.md`` of each subfolder, each under its name;
- ``{{headroom}}``: the Atari headroom runs' table, from their ``summary.json`` and ``metrics.csv``.

Every folder under ``docs/results/`` must belong to exactly one page (``PAGES``); a folder no page lists is an
error, so a new result folder gets a page before the docs build again.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
RESULTS = DOCS / "results"
PROSE = DOCS / "experiments" / "_prose"
README = ROOT / "README.md"
START, END = "<!-- results:start (docs/make_pages.py writes this block) -->", "<!-- results:end -->"


@dataclass(frozen=True)
class Page:
    title: str
    folders: tuple[str, ...]  # the result folders this page cites, the main run first


PAGES: dict[str, Page] = {
    "embodiment_swap": Page(
        "Embodiment swap: pre-train on other bodies, learn the Gripper",
        ("embodiment_swap_state", "embodiment_swap_ablation", "embodiment_swap_raw_scout", "embodiment_swap_state_raw",
         "embodiment_swap_state_t3", "embodiment_swap_state_t1", "embodiment_swap_pixels_cpu",
         "embodiment_swap_pixels_ft_scout", "embodiment_swap_pixels_headroom", "pixels_pretraining_curve", "value_head_probe",
         "trained_unit_probe")),
    "maze": Page(
        "Mazes: the paper's AntMaze protocol, and PointMaze on 2 cores",
        ("antmaze_cpu", "antmaze_oracle_steps", "antmaze_oracle_diagnostics", "antmaze_large_scout",
         "antmaze_probes_methods", "antmaze_dims_probes", "antmaze_dims_cpu", "pointmaze_cpu", "pointmaze_large_scout",
         "pointmaze_umaze_cpu", "pointmaze_probes_methods")),
    "atari": Page("Atari: ICVF on gameplay videos, CQL QR-DQN downstream",
                  ("atari_cpu", "atari_scouts", "atari_headroom", "atari_pretraining_curve")),
    "gridworld": Page("Gridworld: the exact ICVF against the learned one", ("gridworld",)),
    "offline_sanity": Page("Offline learners: sanity checks on CartPole and Pendulum", ("offline_sanity_cqlsac",)),
}


class DirectiveError(SystemExit):
    """A directive that does not resolve (a missing file, key, column or row); the message names them."""

    def __init__(self, message: str) -> None:
        super().__init__(f"docs/make_pages.py: {message}")


def _fmt(x: object, fmt: str) -> str:
    """``x`` through the format spec ``fmt``, which may end with ``/N``: ``x / N`` first."""
    if "/" in fmt:
        fmt, divisor = fmt.rsplit("/", 1)
        x = float(x) / float(divisor)  # type: ignore[arg-type]
    if fmt.endswith("d") and isinstance(x, float) and x.is_integer():
        x = int(x)
    if fmt.endswith(("e", "E")):  # 5.5e-4 as the prose writes it, not 5.5e-04
        return re.sub(r"([eE][+-])0+(?=\d)", r"\1", format(x, fmt)).replace("e+", "e").replace("E+", "E")
    return format(x, fmt)


def _read(path: str) -> str:
    if not (RESULTS / path).is_file():
        raise DirectiveError(f"no file docs/results/{path}")
    return (RESULTS / path).read_text()


_MISSING = object()


def _json_path(node: object, parts: list[str]) -> object:
    """The item that the ``/``-separated path ``parts`` reaches in ``node``, each step the longest run of parts that
    is a key of the object there (a key may hold ``/``), or a list index; ``_MISSING`` where none is."""
    if not parts:
        return node
    if isinstance(node, list):
        try:
            return _json_path(node[int(parts[0])], parts[1:])
        except (IndexError, ValueError):
            return _MISSING
    if isinstance(node, dict):
        for n in range(len(parts), 0, -1):
            if "/".join(parts[:n]) in node:
                found = _json_path(node["/".join(parts[:n])], parts[n:])
                if found is not _MISSING:
                    return found
    return _MISSING


def _json_value(path: str, key: str) -> float:
    node = _json_path(json.loads(_read(path)), key.split("/"))
    if node is _MISSING:
        raise DirectiveError(f"docs/results/{path} has no key {key!r}")
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        raise DirectiveError(f"docs/results/{path}: {key!r} is not a number ({node!r})")
    return node


def _summary_value(folder: str, key: str) -> float:
    return _json_value(f"{folder}/summary.json", key)


def pm(folder: str, key: str, fmt: str = ".3f") -> str:
    """``mean +- std`` of ``TASK/ARM`` in the folder's summary.json."""
    return f"{_fmt(_summary_value(folder, key + '/mean'), fmt)} +- {_fmt(_summary_value(folder, key + '/std'), fmt)}"


def value(path: str, key: str, fmt: str = ".3f") -> str:
    return _fmt(_json_value(path, key), fmt)


def csv_value(path: str, where: str, column: str, fmt: str = ".3f") -> str:
    """``column`` of the one row of the CSV file ``path`` that ``where`` (``name=value,...``) selects."""
    lines = _read(path).splitlines()
    header = lines[0].split(",")
    rows = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:] if line]
    conditions = [c.split("=", 1) for c in where.split(",") if c]
    for name, *_ in conditions + [[column]]:
        if name not in header:
            raise DirectiveError(f"docs/results/{path} has no column {name!r} (it has {header})")
    if any(len(c) != 2 for c in conditions):
        raise DirectiveError(f"docs/results/{path}: a condition of {where!r} is not name=value")
    rows = [r for r in rows if all(r[n] == v for n, v in conditions if v != "last")]
    for name in (n for n, v in conditions if v == "last"):
        top = max((float(r[name]) for r in rows), default=None)
        rows = [r for r in rows if float(r[name]) == top]
    if len(rows) != 1:
        raise DirectiveError(f"docs/results/{path}: {where!r} selects {len(rows)} rows, not one")
    cell = rows[0][column]
    try:
        number = float(cell)
    except ValueError:
        raise DirectiveError(f"docs/results/{path}: {column!r} of {where!r} is not a number ({cell!r})") from None
    return _fmt(number, fmt)


# --- the Atari headroom runs (folded in from docs/results/atari_headroom/make_readme.py)
HEADROOM = RESULTS / "atari_headroom"
HEADROOM_RUNS = {  # folder -> what it changes against atari_cpu's learner (all: Pong, selection seed 100, 20k steps)
    "finetuned_lr1e-4": "end to end from the random initialisation, learning rate 1e-4, n-step 3 (the first scout; "
                        "only bc finished: none and oracle were stopped once bc showed the learner learns nothing)",
    "frozen_std": "the random initialisation frozen, its features standardised (downstream.standardize_features), "
                  "a 256-unit hidden layer, learning rate 1e-3, n-step 3",
    "icvf_frozen": "frozen_std's learner on the ICVF pre-trained 3k steps on the videos (atari_cpu's settings)",
    "nstep1": "frozen_std's none with one-step TD (`downstream.cql.n_step=1`): what n-step 3 buys",
    "frozen_std_s101": "frozen_std's none and oracle on downstream seed 101 (the same random network, seed 100's "
                       "`pretrain.seed`): how much the seed moves them",
}
HEADROOM_ARMS = {"bc": "bc (behaviour cloning)", "none": "none (no pre-training)",
                 "oracle": "oracle (200k labelled transitions of the videos' player)", "icvf_frozen": "icvf_frozen"}


def headroom() -> list[str]:
    out = ["| run | arm | final return | mean over evaluations | returns at 5k / 10k / 15k / 20k steps |",
           "|---|---|---|---|---|"]
    behaviour = None
    for folder in HEADROOM_RUNS:
        path = HEADROOM / folder / "summary.json"
        if not path.is_file():
            continue
        summary = json.loads(path.read_text())
        behaviour = summary.get("pong/behaviour/mean", behaviour)
        curves: dict[str, list[str]] = {}
        metrics = (HEADROOM / folder / "metrics.csv").read_text().splitlines()
        header = metrics[0].split(",")
        for line in metrics[1:]:
            row = dict(zip(header, line.split(","), strict=True))
            curves.setdefault(row["arm"], []).append(f"{float(row['return']):.1f}")
        for key in sorted(k for k in summary if k.endswith("/mean") and k.count("/") == 2):
            _, arm, _ = key.split("/")
            if arm == "behaviour":
                continue
            out.append(f"| `{folder}` | {HEADROOM_ARMS.get(arm, arm)} | {summary[key]:.1f} | "
                       f"{summary[f'pong/{arm}/curve_mean']:.1f} | {' / '.join(curves.get(arm, []))} |")
    if behaviour is not None:
        out.append(f"| | the labelled data's player (epsilon 0.3) | {behaviour:.1f} | | |")
    out += ["", "Runs (each folder holds the experiment's own table.md, metrics.csv, summary.json, probes.json, curves):", ""]
    out += [f"- `{folder}/`: {what}." for folder, what in HEADROOM_RUNS.items() if (HEADROOM / folder).is_dir()]
    diag = json.loads((HEADROOM / "bc_learnability.json").read_text())
    out += ["", "Why the first learner learns nothing: `bc_learnability.py` (behaviour cloning on the first 90% of the",
            "labelled transitions, accuracy on the last 10%; the majority action's share there is the floor).",
            "Accuracy and the number of distinct actions predicted, at the last step each run reached:", "",
            "| variant | steps | held-out accuracy | distinct actions |", "|---|---|---|---|"]
    for name, runs in diag.items():
        step, acc, distinct, _ = runs[-1]
        out.append(f"| `{name}` | {step} | {acc:.3f} | {distinct} |")
    enc = json.loads((HEADROOM / "pretraining" / "encoders.json").read_text())
    log = (HEADROOM / "pretraining" / "progress_nature_release.csv").read_text().splitlines()
    col = log[0].split(",").index("train/adv_positive")
    adv = [float(line.split(",")[col]) for line in log[1:]]
    out += ["", "The two encoders after 3k ICVF steps on the videos (atari_cpu's settings, seed 100;",
            "`pretraining/encoders.py` on the held-out probe episodes; `random_init` is the Nature network's",
            "initialisation, the arms without pre-training). The release encoder's run",
            f"(`pretraining/progress_nature_release.csv`) logged `train/adv_positive` {len(adv)} times, at most {max(adv):g}:",
            "", "| encoder | steps | action probe | feature spread | V(s, z, z) range |", "|---|---|---|---|---|"]
    for name, row in enc.items():
        cells = [str(row.get("steps", "")), f"{row['action_probe']:.3f}"]
        cells += [f"{row[k]:.2e}" if k in row else "" for k in ("feature_spread", "vzz_range")]
        out.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return out


# --- directives
DIRECTIVE = re.compile(r"\{\{(\w+)(?::([^}]*))?\}\}")


def _demote(text: str, levels: int = 2) -> str:
    out, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        if not fenced and re.match(r"#+ ", line):
            line = "#" * levels + line
        out.append(line)
    return "\n".join(out)


def _figure(path: str, prefix: str) -> str:
    if not (RESULTS / path).is_file():
        raise DirectiveError(f"no figure docs/results/{path}")
    return f"![{path}]({prefix}{path})"


def expand(text: str, prefix: str) -> str:
    """Replace every directive in ``text``; ``prefix`` is the path from the output file to docs/results/."""

    def one(match: re.Match) -> str:
        try:
            return resolve(match)
        except DirectiveError as e:
            raise DirectiveError(f"{match.group(0)}: {str(e.code).removeprefix('docs/make_pages.py: ')}") from None
        except (TypeError, ValueError) as e:  # a wrong number of arguments, a bad format spec
            raise DirectiveError(f"{match.group(0)}: {e}") from None

    def resolve(match: re.Match) -> str:
        kind, arg = match.group(1), match.group(2) or ""
        parts = arg.split(":")
        if kind == "table":
            return _read(f"{arg}/table.md").strip()
        if kind == "file":
            return _read(arg).strip()
        if kind == "readme":  # (the README's own directives expanded)
            return _demote(expand(_read(f"{arg}/README.md").strip(), prefix))
        if kind == "figure":
            return _figure(arg, prefix)
        if kind == "pm":
            return pm(*parts)
        if kind == "v":
            return value(*parts)
        if kind == "csv":
            return csv_value(*parts)
        if kind == "subtables":
            return "\n\n".join(f"`{sub.name}/`:\n\n" + (sub / "table.md").read_text().strip()
                                for sub in sorted((RESULTS / arg).iterdir()) if (sub / "table.md").is_file())
        if kind == "headroom":
            return "\n".join(headroom())
        raise DirectiveError(f"unknown directive {match.group(0)!r}")

    return DIRECTIVE.sub(one, text)


def _tree(folder: str) -> list[str]:
    files = sorted(p.relative_to(RESULTS / folder).as_posix() for p in (RESULTS / folder).rglob("*") if p.is_file())
    return files


def experiment_page(name: str, page: Page) -> str:
    prose = (PROSE / f"{name}.md").read_text()
    body = expand(prose, "../results/")
    lines = [f"# {page.title}", "", "<!-- generated by docs/make_pages.py from docs/experiments/_prose/"
             f"{name}.md and docs/results/: edit those, then run python docs/make_pages.py -->", "", body.strip(), "",
             "## Result folders", "",
             "Every number on this page is read from these folders (`summary.json`, `table.md`, the JSON files):", ""]
    for folder in page.folders:
        files = _tree(folder)
        lines.append(f"- `docs/results/{folder}/`: {', '.join(f'`{f}`' for f in files)}")
    return "\n".join(lines) + "\n"


# --- the headline table (README and docs/experiments/index.md): one row per experiment
def headline_rows(link: str) -> list[str]:
    """``link`` is the path from the output file to docs/experiments/."""
    swap, pix, ant, pm_large, umaze = ("embodiment_swap_state", "embodiment_swap_pixels_cpu", "antmaze_cpu",
                                       "pointmaze_cpu", "pointmaze_umaze_cpu")
    atari, grid, sanity = "atari_cpu", "gridworld/metrics.json", "offline_sanity_cqlsac/run5_alpha5_20k_metrics.json"
    rows = [
        ("embodiment_swap", "Embodiment swap, State (XMagical; IQL on 10k Gripper transitions, 3 seeds)",
         f"icvf_cross {pm(swap, 'gripper/icvf_cross')}, none {pm(swap, 'gripper/none')}, "
         f"rlv_cross {pm(swap, 'gripper/rlv_cross')}, oracle {pm(swap, 'gripper/oracle')}",
         "no representation is above IQL from scratch beyond the seeds' spread; relabelling the passive frames (RLV) is"),
        ("embodiment_swap", "Embodiment swap, Pixels (48 px, 3 seeds)",
         f"icvf_cross {pm(pix, 'gripper/icvf_cross')}, none {pm(pix, 'gripper/none')}, oracle {pm(pix, 'gripper/oracle')}",
         "little headroom (the oracle is near none), and the frozen ICVF arms fall below none"),
        ("maze", "AntMaze medium / large diverse (goal 4 cells away, 3 seeds)",
         f"icvf {pm(ant, 'antmaze-medium-diverse/icvf', '.2f')} / {pm(ant, 'antmaze-large-diverse/icvf', '.2f')}, "
         f"none {pm(ant, 'antmaze-medium-diverse/none', '.2f')} / {pm(ant, 'antmaze-large-diverse/none', '.2f')}, "
         f"oracle {pm(ant, 'antmaze-medium-diverse/oracle', '.2f')} / {pm(ant, 'antmaze-large-diverse/oracle', '.2f')}",
         "icvf above none in the mean on both, inside the seeds' spread; the oracle has no headroom either"),
        ("maze", "PointMaze Large / UMaze (3 seeds)",
         f"icvf {pm(pm_large, 'pointmaze-large/icvf', '.2f')} / {pm(umaze, 'pointmaze-umaze/icvf', '.2f')}, "
         f"none {pm(pm_large, 'pointmaze-large/none', '.2f')} / {pm(umaze, 'pointmaze-umaze/none', '.2f')}",
         "no headroom (the oracle is not above none); icvf is unstable across seeds on Large and within the spread on "
         "UMaze"),
        ("atari", "Atari Pong / Breakout (CPU sizes, 2 seeds)",
         f"icvf {pm(atari, 'pong/icvf', '.1f')} / {pm(atari, 'breakout/icvf', '.1f')}, "
         f"none {pm(atari, 'pong/none', '.1f')} / {pm(atari, 'breakout/none', '.1f')}",
         "nothing about pre-training: every arm plays one constant action; the headroom scouts explain why"),
        ("gridworld", "Gridworld, exact ICVF (one seed)",
         f"Spearman of V(s, s_z, z) {value(grid, 'spearman_vzz')}; probe error {value(grid, 'probe_rel_error')} "
         f"(random network {value(grid, 'probe_rel_error_random')}, best 16-d {value(grid, 'probe_rel_error_svd')})",
         "the learned ICVF ranks states as the exact one does (target 0.9), and a linear probe reads goal values from phi"),
        ("offline_sanity", "Offline learners, Pendulum CQLSAC (20k steps)",
         f"return {value(sanity, 'pendulum_cqlsac_learned_return', '.1f')} from behaviour data at "
         f"{value(sanity, 'pendulum_cqlsac_behaviour_return', '.1f')}",
         "the learners learn: far above the behaviour that made the data"),
    ]
    out = ["| experiment | headline numbers (final score, mean +- std over seeds) | reading | page |",
           "|---|---|---|---|"]
    out += [f"| {what} | {numbers} | {reading} | [{page}]({link}{page}.md) |" for page, what, numbers, reading in rows]
    return out


def experiments_index() -> str:
    lines = ["# Experiments", "", "<!-- generated by docs/make_pages.py -->", "",
             "Each page says what its experiment asks, the command, the tables and plots, the reading and the",
             "diagnostics. The headline numbers (the same table as the README's):", "", *headline_rows(""), "",
             "```{toctree}", ":maxdepth: 1", "", *PAGES, "```"]
    return "\n".join(lines) + "\n"


def readme_text() -> str:
    text = README.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"README.md lacks the markers {START!r} and {END!r}")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return head + START + "\n" + "\n".join(headline_rows("docs/experiments/")) + "\n" + END + tail


# --- the API reference pages
API_PAGES: dict[str, tuple[str, str, tuple[tuple[str, tuple[str, ...]], ...]]] = {
    "pretraining": ("Pre-training", "The ICVF pretrainer, the method registry, the comparison methods and the "
                    "trainer loop they share.",
                    (("sb3_icvf.icvf", ()), ("sb3_icvf.methods", ()),
                     ("sb3_icvf.baselines", (":exclude-members: DOMAINS, METHODS, PAPER_ALPHA, load_pretrainer, "
                                             "make_pretrainer, method_class, paper_alpha",)),
                     ("sb3_icvf.pretrain", ()), ("sb3_icvf.checkpoint", ()), ("sb3_icvf.distributed", ()),
                     ("sb3_icvf.data.sharding", ()))),
    "features": ("Features extractor and regulariser", "How a checkpoint becomes an SB3 learner's features, and "
                 "the pre-training loss as a regulariser.",
                 (("sb3_icvf.extractor", ()), ("sb3_icvf.regularizer", ()))),
    "algos": ("Offline learners", "IQL, CQLSAC and CQLQRDQN in SB3 form, and the offline learn loop they share.",
              (("sb3_icvf.algos", ()),)),
    "data": ("Datasets", "Passive and labelled datasets, goal sampling, augmentation, DQN-Replay and video ingestion.",
             (("sb3_icvf.data", ()), ("sb3_icvf.data.io", ()), ("sb3_icvf.data.npy_folder", ()))),
    "nets": ("Networks", "Encoders, batched ensembles and the ICVF value heads.", (("sb3_icvf.nets", ()),)),
    "collect": ("Collection", "Behaviour data from the project's environments, and the public maze datasets.",
                (("sb3_icvf.collect", ()), ("sb3_icvf.collect.sweep", (":no-members:",)), ("sb3_icvf.collect.maze", ()),
                 ("sb3_icvf.collect.antmaze", ()), ("sb3_icvf.collect.atari", ()),
                 ("sb3_icvf.collect.ant_controller", ()), ("sb3_icvf.collect.maze_loaders", ()))),
    "rlv_probes": ("RLV, probes and errors", "Relabelling passive data (RLV), the representation probes, and the "
                   "error type for unreadable files.",
                   (("sb3_icvf.rlv", ()), ("sb3_icvf.probes", ()), ("sb3_icvf.errors", ()))),
    "zoo": ("rl-zoo entry and experiments", "The rl-baselines3-zoo entry (`python -m sb3_icvf.zoo`) and the "
            "registry of the paper's experiments.", (("sb3_icvf.zoo", ()), ("sb3_icvf.experiments", ()))),
    "framework": ("Experiment framework", "What an experiment package is built on (add one by writing a config, "
                  "an arm registry, its stages and a report on these), and the probe registry of `sb3-icvf probe`.",
                  tuple((f"sb3_icvf.experiments.framework.{m}", ())
                        for m in ("protocol", "config", "arms", "units", "report", "cache"))
                  + (("sb3_icvf.experiments.probes", ()),)),
    "envs": ("Environments", "The gridworld, SweepToTop, Atari and maze environments (the `envs` package).",
             (("envs", ()), ("envs.gridworld", ()), ("envs.sweep", ()), ("envs.sweep.env", ()), ("envs.sweep.world", ()),
              ("envs.sweep.render", ()), ("envs.sweep.embodiments", ()), ("envs.sweep.entities", ()),
              ("envs.atari", ()), ("envs.maze", ()),
              ("envs.maze.ant_direction", ()))),
}


def _undocumented_constants(module: str, options: tuple[str, ...]) -> list[tuple[str, str]]:
    """The public constants of ``module`` that autodoc skips (no ``#:`` comment in the module itself), each
    with the comment of the submodule that defines it, where one has it."""
    import importlib
    import inspect
    import pkgutil

    from sphinx.pycode import ModuleAnalyzer

    mod = importlib.import_module(module)
    excluded = {n.strip() for o in options if o.startswith(":exclude-members:") for n in o.split(":", 2)[2].split(",")}
    if ":no-members:" in options:
        return []
    own = ModuleAnalyzer.for_module(module).find_attr_docs()
    sources = [module]
    if hasattr(mod, "__path__"):
        sources += [f"{module}.{m.name}" for m in pkgutil.iter_modules(mod.__path__)]
    out = []
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if name in excluded or name.startswith("__") or ("", name) in own:
            continue
        if inspect.isclass(obj) or inspect.isroutine(obj) or inspect.ismodule(obj):
            continue
        doc = ""
        for src in sources[1:]:
            try:
                docs = ModuleAnalyzer.for_module(src).find_attr_docs()
            except Exception:  # a submodule that cannot be analysed (compiled, ...)
                continue
            if ("", name) in docs:
                doc = " ".join(line.strip() for line in docs[("", name)] if line.strip())
                break
        out.append((name, doc))
    return out


def api_page(title: str, intro: str, modules: tuple[tuple[str, tuple[str, ...]], ...]) -> str:
    lines = [f"# {title}", "", "<!-- generated by docs/make_pages.py -->", "", intro]
    for module, options in modules:
        lines += ["", f"## `{module}`", "", "```{eval-rst}", f".. automodule:: {module}", *[f"   {o}" for o in options]]
        for name, doc in _undocumented_constants(module, options):
            lines += ["", f".. py:data:: {module}.{name}", "", f"   {doc or 'A public constant (no docstring yet).'}"]
        lines.append("```")
    return "\n".join(lines) + "\n"


# --- driver
def outputs() -> dict[Path, str]:
    folders = {p.name for p in RESULTS.iterdir() if p.is_dir()}
    cited = [f for page in PAGES.values() for f in page.folders]
    missing = sorted(folders - set(cited))
    if missing:
        raise SystemExit(f"docs/make_pages.py: result folders no page cites (add them to PAGES or remove them): "
                         f"{missing}")
    gone = sorted(set(cited) - folders)
    if gone:
        raise SystemExit(f"docs/make_pages.py: PAGES names folders that do not exist: {gone}")
    out = {DOCS / "experiments" / f"{name}.md": experiment_page(name, page) for name, page in PAGES.items()}
    out[DOCS / "experiments" / "index.md"] = experiments_index()
    out[README] = readme_text()
    for name, spec in API_PAGES.items():
        out[DOCS / "api" / f"{name}.md"] = api_page(*spec)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 when a file is out of date")
    args = parser.parse_args(argv)
    stale = []
    for path, text in outputs().items():
        if path.is_file() and path.read_text() == text:
            continue
        stale.append(path.relative_to(ROOT).as_posix())
        if not args.check:
            path.write_text(text)
    if args.check and stale:
        print("out of date (run python docs/make_pages.py):", ", ".join(stale))
        return 1
    if not args.check:
        print(f"wrote {len(stale)} file(s)" + (f": {', '.join(stale)}" if stale else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
