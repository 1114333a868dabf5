"""The one experiment framework every experiment package is built on, one module per concern:

- :mod:`~.config`: config sections (``from_dict`` / ``to_dict`` / ``from_yaml``), key checks, ``--set``
  overrides (:func:`~.config.apply_overrides`) and :func:`~.config.load_config`, the shared ``pretrain``
  section;
- :mod:`~.cache`: cache keys from meaning, and the provenance of cached files;
- :mod:`~.arms`: arm registries;
- :mod:`~.units`: the worker pool, resumable pre-training and offline-learner units, finished-unit reuse;
- :mod:`~.report`: metrics CSV, learning curves, bars, tables, ``summary.json``;
- :mod:`~.protocol`: the :class:`~.protocol.Experiment` protocol the command line reads;
- :mod:`~.script`: the shared entry of the thin scripts.

Nothing here imports an experiment package: experiments import the framework, never the reverse. Import
from the submodules (this package imports nothing, so it stays light).
"""

__all__: list[str] = []  # import from the submodules
