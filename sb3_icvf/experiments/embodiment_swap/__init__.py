"""The embodiment-swap experiment (the paper's XMagical setting): pre-train on other bodies' passive
frames, learn the Gripper offline from a little actionful data, and compare arms in one table.

Stages, each cached by the settings that make it and the stage's :data:`CACHE_VERSION` (see
:mod:`sb3_icvf.experiments.framework.cache`), so a rerun recomputes only what changed and an interrupted run
resumes where it stopped:

1. **collect**: per embodiment, ``frames`` SweepToTop transitions on TestLayout, ``expert_fraction`` of
   them from an expert and the rest from a suboptimal (noisy) version of it, in one shared State layout;
2. **pretrain**: one ICVF per pre-training arm and seed on its passive frames (actions and rewards
   dropped); ``fit`` checkpoints, so a stopped pre-training continues;
3. **downstream**: per seed and arm, the offline learner ``downstream.algo`` (IQL, or CQLSAC: the paper's
   XMagical learner) or behaviour cloning on the arm's labelled Gripper data, with the representation plugged
   in by the arm's mode, evaluated every ``eval_interval`` gradient steps on ``eval_episodes`` TestLayout
   episodes whose seeds no dataset uses;
4. **report**: metrics CSV, markdown table, learning curves, V(s, z, z) along an expert episode,
   linear probes of the Gripper's returns, and ``summary.json`` (``{task}/{arm}/mean|std|n_seeds``).

Arms are registry entries (:data:`ARMS`, :func:`register_arm`), so further methods join by name.

``downstream.algo: cqlsac`` trains :class:`~sb3_icvf.algos.CQLSAC` (keywords in ``downstream.cqlsac``) in
place of IQL, with one encoder shared by critic and actor, the actor reading it detached (so only the critic's
loss, and the regulariser, move it), initialised from phi in the representation arms (``placement: shared``;
CQLSAC has no V for ``v_only``). ``placement: each`` gives every network its own encoder instead, a copy of phi
in the representation arms, each trained by its own network's loss: the actor's copy by the actor's loss. Under it the ``rlv`` arms train CQLSAC on the
labelled plus relabelled data; the ``bc`` arms stay IQL's actor at temperature 0 (behaviour cloning does not
depend on the RL learner), so they are the same reference under either algo and keep their keys.
``placement: critic`` (IQL) gives V and Q one encoder, phi's in the representation arms, and the actor its own
(a copy of phi there), so the advantage Q - V compares two heads on the same features.

The package reads top to bottom: :mod:`.arms`, :mod:`.config`, :mod:`.stages`, :mod:`.probes`, :mod:`.report`.
"""

from __future__ import annotations

from sb3_icvf.experiments.embodiment_swap.arms import (
    _STICKS,
    ALGOS,
    ARM_SETTING_KEYS,
    ARMS,
    CQLSAC_SET_BY_EXPERIMENT,
    DATA_SEED_STRIDE,
    EMBODIMENTS,
    LEARNERS,
    MODES,
    PLACEMENTS,
    TARGET,
    TASK,
    ArmSpec,
    arm_setting,
    pretrains,
    register_arm,
    unit_algo,
)
from sb3_icvf.experiments.embodiment_swap.config import DataConfig, DownstreamConfig, SwapConfig
from sb3_icvf.experiments.embodiment_swap.probes import (
    actor_responsiveness,
    cqlsac_unit_links,
    discounted_returns,
    plot_vzz,
    probe_rows,
    random_init_features,
    run_probes,
    state_targets,
    state_twin,
    trained_unit_probe,
    value_head_layers,
    value_head_probe,
)
from sb3_icvf.experiments.embodiment_swap.report import (
    finished_units,
    plot_curves,
    run_embodiment_swap,
    summarise,
)
from sb3_icvf.experiments.embodiment_swap.stages import (
    CACHE_VERSION,
    build_unit,
    check_layout,
    collect_one,
    collect_specs,
    data_path,
    downstream_one,
    episode_steps,
    evaluate,
    labelled_data,
    load_embodiment,
    make_env,
    passive_frames,
    pretrain_key,
    pretrain_one,
    pretrain_path,
    shares_untrained_encoder,
    unit_key,
    unit_learner,
    unit_partial,
    unit_path,
)
from sb3_icvf.experiments.framework.report import read_metrics

__all__ = [
    "ALGOS", "ARMS", "ARM_SETTING_KEYS", "CACHE_VERSION", "CQLSAC_SET_BY_EXPERIMENT", "DATA_SEED_STRIDE",
    "EMBODIMENTS", "LEARNERS", "MODES", "PLACEMENTS", "TARGET", "TASK", "_STICKS", "ArmSpec", "DataConfig",
    "DownstreamConfig", "SwapConfig", "arm_setting", "build_unit", "check_layout", "collect_one", "collect_specs",
    "data_path", "discounted_returns", "downstream_one", "episode_steps", "evaluate", "finished_units",
    "labelled_data", "load_embodiment", "make_env", "passive_frames", "plot_curves", "plot_vzz", "pretrain_key",
    "pretrain_one", "pretrain_path", "pretrains", "read_metrics", "register_arm", "run_embodiment_swap",
    "actor_responsiveness", "cqlsac_unit_links", "probe_rows", "random_init_features", "run_probes", "shares_untrained_encoder", "state_targets", "state_twin", "summarise", "trained_unit_probe",
    "unit_algo", "unit_key", "unit_learner", "unit_partial", "unit_path", "value_head_layers", "value_head_probe",
]
