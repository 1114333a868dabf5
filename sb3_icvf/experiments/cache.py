"""Deprecated alias: the cache keys and provenance live in :mod:`sb3_icvf.experiments.framework.cache`.

This name is that module itself (not a copy), so ``from sb3_icvf.experiments import cache`` and patches of
its functions reach the framework's code.
"""

from __future__ import annotations

import sys

from sb3_icvf.experiments.framework import cache as _cache

sys.modules[__name__] = _cache
