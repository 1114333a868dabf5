"""The paper's experiments, one small package each (config, arms, stages, probes, report) on one framework
(:mod:`sb3_icvf.experiments.framework`), and their registry: :data:`EXPERIMENTS`, :func:`get_experiment`.

The registry's entries import their package on first use, so importing this one imports no torch.
"""

from __future__ import annotations

from sb3_icvf.experiments.framework.protocol import Experiment, ExperimentSpec

#: Every experiment by registry name (lazy: a package is imported when its config class or run is asked for).
EXPERIMENTS: dict[str, Experiment] = {
    spec.name: spec
    for spec in (
        ExperimentSpec(
            name="embodiment_swap",
            summary="Does an ICVF pre-trained on other bodies' passive frames help the Gripper learn offline?",
            module="sb3_icvf.experiments.embodiment_swap", config="SwapConfig", runner="run_embodiment_swap",
            outputs="config.yaml, metrics.csv, table.md, learning_curves.png, final_scores.png, "
                    "vzz_expert_episode.png, probes.json, summary.json",
            smoke_config="embodiment_swap_smoke.yml", report_only=True,
        ),
        ExperimentSpec(
            name="maze",
            summary="Table 3: does an ICVF pre-trained on passive maze frames help IQL reach a goal?",
            module="sb3_icvf.experiments.maze", config="MazeConfig", runner="run_maze",
            outputs="config.yaml, metrics.csv, table.md, learning_curves.png, summary.json",
            smoke_config="antmaze_smoke.yml", report_only=True, partial_reports=True,
        ),
        ExperimentSpec(
            name="atari",
            summary="Figure 4: does an ICVF pre-trained on gameplay videos help CQL QR-DQN learn offline?",
            module="sb3_icvf.experiments.atari", config="AtariConfig", runner="run_atari",
            outputs="config.yaml, metrics.csv, table.md, learning_curves.png, vzz_probe_episode.png, probes.json, "
                    "summary.json",
            smoke_config="atari_smoke.yml", report_only=True,
        ),
        ExperimentSpec(
            name="gridworld",
            summary="Does the learned ICVF match the exact one on a four-rooms grid, and does phi(s) hold its values?",
            module="sb3_icvf.experiments.gridworld", config="GridworldConfig", runner="run_gridworld_experiment",
            smoke_config="gridworld_smoke.yml",
            outputs="config.json, metrics.json, gridworld_icvf.png, summary.json",
        ),
        ExperimentSpec(
            name="offline_sanity",
            summary="Do the offline learners (CQL QR-DQN, IQL, CQLSAC) beat their noisy behaviour data on real tasks?",
            module="sb3_icvf.experiments.offline_sanity", config="OfflineSanityConfig", runner="run_offline_sanity",
            smoke_config="offline_sanity_smoke.yml",
            outputs="config.json, metrics.json, summary.json",
        ),
    )
}


def get_experiment(name: str) -> Experiment:
    """The registered experiment ``name``; a ValueError naming it and listing the valid names otherwise."""
    try:
        return EXPERIMENTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown experiment {name!r}; valid: {', '.join(sorted(EXPERIMENTS))}") from None


__all__ = ["EXPERIMENTS", "Experiment", "ExperimentSpec", "get_experiment"]
