"""The headroom scout's table from its units' evaluation rows, finished or stopped part-way (a unit writes its
rows at every evaluation, so a unit stopped early still says what it reached): ``scout.csv`` (every
evaluation), ``summary.json`` (per variant and arm: the last step reached, its score, the best score and the
issue's two tests: oracle >= 0.5, and oracle >= 3x none) and ``table.md``.

Usage: ``python collect_rows.py OUT_DIR VARIANT:ARM:LEARNER:UNIT.json [...]`` (UNIT.json a unit's record under
the run's cache, e.g. ``results/cache/embodiment_swap/cqlsac/oracle-s100-<key>.json``).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    out, items = Path(argv[0]), argv[1:]
    rows, summary = [], {}
    for item in items:
        variant, arm, learner, path = item.split(":", 3)
        unit = json.loads(Path(path).read_text())
        evals = [r for r in unit["rows"] if "eval_score" in r]
        for r in evals:
            rows.append({"variant": variant, "arm": arm, "learner": learner, "seed": r["seed"], "step": r["step"],
                         "eval_score": r["eval_score"], "eval_score_std": r["eval_score_std"], "seconds": r["seconds"]})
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
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "scout.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    lines = ["| variant | arm | learner | evaluations (step: eval_score) | last step | last score |", "|---|---|---|---|---|---|"]
    for item in items:
        variant, arm, learner, _ = item.split(":", 3)
        evals = [r for r in rows if r["variant"] == variant and r["arm"] == arm]
        curve = ", ".join(f"{r['step']}: {r['eval_score']:.3f}" for r in evals)
        lines.append(f"| {variant} | {arm} | {learner} | {curve} | {evals[-1]['step']} | {evals[-1]['eval_score']:.3f} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
