"""The Atari experiment (the paper's "Learning from YouTube videos", Figure 4): pre-train on gameplay videos
that are not the agent's own frames, then learn offline with CQL QR-DQN from 100k actionful transitions.

Stages per game, each cached by the settings that make it and the stage's :data:`CACHE_VERSION` (see
:mod:`sb3_icvf.experiments.framework.cache`; an interrupted run resumes):

1. **data**:
   - *passive*: by default ``videos.videos`` corrupted gameplay videos made here (colour shift, offset and
     scaled window, logo, blur, dropped frames; :func:`envs.atari.write_game_video`), played by the RAM
     controller at ``videos.epsilon`` (not the downstream data's player), ingested with their manifest
     into 84 x 84 frames; ``videos.video_dir`` (and ``videos.manifest``) use a folder of the user's own
     videos instead (e.g. the paper's table, ``zoo_configs/atari_youtube_videos.yaml``);
   - *labelled*: ``labelled.transitions`` transitions of the RAM controller at ``labelled.epsilon`` (or a
     uniform sample of DQN-Replay checkpoints when ``labelled.replay_dir`` is given);
   - *oracle*: the videos' player recorded with its true actions and rewards on clean frames (made here, so
     only with generated videos): the learner's upper bound on what the passive play holds;
   - *probe*: held-out episodes of the controller at epsilon 0 (a strong player) for the action probe;
2. **pretrain**: per game, method and seed the representation on the passive frames (ICVF: Nature CNN on
   (4, 84, 84) stacks, the release's Atari goal sampling, pad-8 shifts with contrast and brightness jitter);
   the ``none`` and ``oracle`` arms start from the same network randomly initialised (no pre-training),
   which is also the probe's ``random`` encoder;
3. **downstream**: per game, arm and seed, :class:`~sb3_icvf.algos.CQLQRDQN` with the representation as its
   features extractor, ``frozen``, ``finetuned`` or ``regularised`` (finetuned with ``alpha`` x the
   pre-training loss on passive batches; the paper's alpha 10); mean return over ``eval_episodes``
   episodes with sticky actions, every ``eval_interval`` gradient steps and at the end;
4. **report**: metrics CSV, table (arms x games, mean +- std over seeds), learning curves, V(s, z, z) along
   a probe episode for a few intentions, the action probe (``probes.json``) and ``summary.json``
   (``{game}/{arm}/mean|std|n_seeds``, game in lower case).

Arms are registry entries (:data:`ARMS`, :func:`register_arm`): comparison methods join by name.

The package reads top to bottom: :mod:`.arms`, :mod:`.config`, :mod:`.stages`, :mod:`.probes`, :mod:`.report`.
"""

from __future__ import annotations

from sb3_icvf.data.passive import PassiveDataset
from sb3_icvf.experiments.atari.arms import (
    ARMS,
    BC_KWARGS,
    ICVF_PRETRAIN,
    LABELS,
    LEARNERS,
    MODES,
    SHARED_PRETRAIN,
    ArmSpec,
    arm_setting,
    method_of,
    register_arm,
)
from sb3_icvf.experiments.atari.config import (
    AtariConfig,
    DownstreamConfig,
    LabelledConfig,
    PretrainConfig,
    ProbeConfig,
    VideoConfig,
    pretrain_overrides,
)
from sb3_icvf.experiments.atari.probes import action_probes, linear_probe_accuracy, plot_vzz, probe_split
from sb3_icvf.experiments.atari.report import behaviour_return, finished_units, run_atari, summarise
from sb3_icvf.experiments.atari.stages import (
    CACHE_VERSION,
    arm_checkpoint,
    downstream_one,
    evaluate,
    final_model_path,
    labelled_path,
    labelled_spec,
    make_data,
    make_eval_env,
    make_labelled,
    make_oracle,
    make_passive,
    make_probe,
    oracle_path,
    oracle_spec,
    passive_path,
    passive_spec,
    pretrain_one,
    pretrain_path,
    probe_path,
    unit_key,
    unit_path,
)
from sb3_icvf.experiments.framework.units import freeze_code

__all__ = [
    "ARMS", "BC_KWARGS", "CACHE_VERSION", "ICVF_PRETRAIN", "LABELS", "LEARNERS", "MODES", "SHARED_PRETRAIN",
    "ArmSpec", "AtariConfig", "DownstreamConfig", "LabelledConfig", "PassiveDataset", "PretrainConfig",
    "ProbeConfig", "VideoConfig", "action_probes", "arm_checkpoint", "arm_setting", "behaviour_return",
    "downstream_one", "evaluate", "final_model_path", "finished_units", "freeze_code", "labelled_path",
    "labelled_spec", "linear_probe_accuracy", "make_data", "make_eval_env", "make_labelled", "make_oracle",
    "make_passive", "make_probe", "method_of", "oracle_path", "oracle_spec", "passive_path", "passive_spec",
    "plot_vzz", "pretrain_one", "pretrain_overrides", "pretrain_path", "probe_path", "probe_split",
    "register_arm", "run_atari", "summarise", "unit_key", "unit_path",
]
