"""The headroom scout's table from its units' evaluation rows, finished or stopped part-way (a unit writes its
rows at every evaluation, so a unit stopped early still says what it reached): ``scout.csv`` (every
evaluation), ``summary.json`` (per variant and arm: the last step reached, its score, the best score and the
issue's two tests: oracle >= 0.5, and oracle >= 3x none) and ``table.md``.

Usage: ``python collect_rows.py OUT_DIR VARIANT:ARM:LEARNER:UNIT.json [...] [--floor FLOOR.json ...]
[--keep scout.csv]`` (UNIT.json a unit's record under the run's cache, e.g.
``results/cache/embodiment_swap/cqlsac/oracle-s100-<key>.json``). ``--keep`` starts from a scout table already
written (its units, in its order, whose caches may be gone); a unit named again on the command line replaces its
rows there, and new units follow.
With ``--floor`` (``constant_floor.py``'s output) the table gives each unit it evaluated the score of its own
mean action held constant ("frame-blind twin"), and ``summary.json`` the floor (the best frame-blind score
there) and, per variant, whether the oracle's last score clears it: a margin over ``none`` below that floor
can be two constant actions.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    argv, floors = list(argv), []
    while "--floor" in argv:
        at = argv.index("--floor")
        floors.append(json.loads(Path(argv[at + 1]).read_text()))
        del argv[at:at + 2]
    keep = None
    if "--keep" in argv:
        at = argv.index("--keep")
        keep = Path(argv[at + 1])
        del argv[at:at + 2]
    twins = {r["label"].removesuffix(" (its mean action, held)"): r["eval_score"] for f in floors for r in f["rows"]
             if r["label"].endswith(" (its mean action, held)")}
    floor = max((r["eval_score"] for f in floors for r in f["rows"] if "action" in r), default=None)
    out = Path(argv[0])
    units: dict[tuple[str, str], tuple[str, list[dict]]] = {}  # (variant, arm) -> (learner, its evaluations)
    if keep is not None:
        with open(keep, newline="") as f:
            for r in csv.DictReader(f):
                row = {**r, "seed": int(r["seed"]), "step": int(r["step"]), "eval_score": float(r["eval_score"]),
                       "eval_score_std": float(r["eval_score_std"]), "seconds": float(r["seconds"])}
                units.setdefault((r["variant"], r["arm"]), (r["learner"], []))[1].append(row)
    for item in argv[1:]:
        variant, arm, learner, path = item.split(":", 3)
        unit = json.loads(Path(path).read_text())
        units[(variant, arm)] = (learner, [
            {"variant": variant, "arm": arm, "learner": learner, "seed": r["seed"], "step": r["step"],
             "eval_score": r["eval_score"], "eval_score_std": r["eval_score_std"], "seconds": r["seconds"]}
            for r in unit["rows"] if "eval_score" in r])
    rows, summary = [r for _, evals in units.values() for r in evals], {}
    if floor is not None:
        summary["frame_blind_floor"] = floor
    for (variant, arm), (_, evals) in units.items():
        last = evals[-1]
        summary[f"{variant}/{arm}/last_step"] = last["step"]
        summary[f"{variant}/{arm}/last_score"] = last["eval_score"]
        summary[f"{variant}/{arm}/best_score"] = max(r["eval_score"] for r in evals)
        summary[f"{variant}/{arm}/seconds"] = last["seconds"]
    for variant in dict.fromkeys(r["variant"] for r in rows):
        oracle = summary.get(f"{variant}/oracle/last_score")
        none = summary.get(f"{variant}/none/last_score")
        if oracle is not None:
            summary[f"{variant}/oracle_at_least_0.5"] = oracle >= 0.5
        if oracle is not None and none is not None:
            summary[f"{variant}/oracle_at_least_3x_none"] = oracle >= 3 * none and oracle > 0
        if oracle is not None and floor is not None:
            summary[f"{variant}/oracle_above_frame_blind_floor"] = oracle > floor
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "scout.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    head = "| variant | arm | learner | evaluations (step: eval_score) | last step | last score |"
    lines = [head + (" frame-blind twin |" if twins else ""), "|---|---|---|---|---|---|" + ("---|" if twins else "")]
    for (variant, arm), (learner, evals) in units.items():
        curve = ", ".join(f"{r['step']}: {r['eval_score']:.3f}" for r in evals)
        line = f"| {variant} | {arm} | {learner} | {curve} | {evals[-1]['step']} | {evals[-1]['eval_score']:.3f} |"
        if twins:  # the twin of the unit's last model, or of a partial one (label "variant/arm@step")
            found = [f"{v:.3f}" + (f" (at {k.split('@')[1]})" if "@" in k else "") for k, v in twins.items()
                     if k.split("@")[0] == f"{variant}/{arm}"]
            line += f" {', '.join(found) or '-'} |"
        lines.append(line)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
