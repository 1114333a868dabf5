"""Linear probes and rank statistics that measure what a representation knows."""

from __future__ import annotations

import numpy as np


def linear_probe_rel_error(features: np.ndarray, targets: np.ndarray) -> float:
    """Relative error of a least-squares linear fit (with bias) of ``targets`` from ``features``.

    ``features``: ``(N, d)``; ``targets``: ``(N,)`` or ``(N, K)`` (K targets, fitted separately).
    Returns ``||fit - y|| / ||y - mean(y)||`` over all targets together.
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    if y.ndim == 1:
        y = y[:, None]
    if x.ndim != 2 or x.shape[0] != y.shape[0]:
        raise ValueError(f"features {x.shape} and targets {y.shape} must have the same number of rows")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("features and targets must be finite")
    design = np.concatenate([x, np.ones((x.shape[0], 1))], axis=1)
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = design @ coef - y
    spread = y - y.mean(axis=0, keepdims=True)
    denom = np.linalg.norm(spread)
    if denom == 0:
        raise ValueError("targets are constant; the relative error is undefined")
    return float(np.linalg.norm(resid) / denom)


def feature_spread(features: np.ndarray) -> float:
    """How much a representation moves between states: the mean over features of their std over the
    states, over the mean magnitude of phi. Near 0 phi is (almost) one constant vector, however much a
    standardising probe still reads from its small differences."""
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"features must be (N >= 2, d), got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError("features must be finite")
    scale = float(np.abs(x).mean())
    return float(x.std(0).mean() / scale) if scale > 0 else 0.0


def svd_features(value_matrix: np.ndarray, d: int) -> np.ndarray:
    """The best ``d``-dimensional linear state features for a ``(goals, states)`` value matrix."""
    centred = value_matrix - value_matrix.mean(axis=1, keepdims=True)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return vt[:d].T


def rankdata(x: np.ndarray) -> np.ndarray:
    """Ranks with ties averaged (as ``scipy.stats.rankdata``), vectorised."""
    x = np.asarray(x).ravel()
    order = np.argsort(x, kind="mergesort")
    sorted_x = x[order]
    boundaries = np.flatnonzero(np.diff(sorted_x)) + 1
    starts = np.concatenate([[0], boundaries])
    ends = np.concatenate([boundaries, [len(x)]])
    avg = (starts + ends - 1) / 2.0 + 1.0
    ranks_sorted = np.repeat(avg, ends - starts)
    ranks = np.empty(len(x))
    ranks[order] = ranks_sorted
    return ranks


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation of two equal-size arrays."""
    ra, rb = rankdata(a), rankdata(b)
    if ra.shape != rb.shape:
        raise ValueError(f"arrays differ in size: {ra.shape} vs {rb.shape}")
    return float(np.corrcoef(ra, rb)[0, 1])
