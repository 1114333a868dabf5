"""Deprecated alias: the maze probes live in :mod:`sb3_icvf.experiments.maze.probes` (this name is that
module itself)."""

from __future__ import annotations

import sys

from sb3_icvf.experiments.maze import probes as _probes

sys.modules[__name__] = _probes
