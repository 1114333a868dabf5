"""Linear probes and rank statistics that measure what a representation knows."""

from __future__ import annotations

from typing import Any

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
    # integer rows (uint8 frames) are finite by type: no float-sized mask of every frame
    if not ((np.issubdtype(x.dtype, np.integer) or np.isfinite(x).all()) and np.isfinite(y).all()):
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


def feature_scale(train: np.ndarray, floor: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature mean and std of the probes' training rows, the std floored at ``floor`` times the median.

    A ReLU unit that is dead on the training rows (std 0, standardised as std + 1e-6) would be scaled by 1e6
    and turn one held-out activation into an input of about 1e5, wrecking a probe fitted without it
    (an AntMaze-large decoder read x, y back with relative error 3.7); the floor keeps such units at the
    scale of the rest, and leaves every unit above it standardised as before.
    """
    if train.ndim != 2 or len(train) < 2:
        raise ValueError(f"feature_scale needs a (rows >= 2, features) array; got shape {train.shape}")
    sd = train.std(0)
    return train.mean(0), np.maximum(sd, max(floor * float(np.median(sd)), 1e-6))


def mlp_probe_r2(
    features: np.ndarray, targets: np.ndarray, test: np.ndarray, *, hidden: tuple[int, ...] = (256, 256),
    steps: int = 5000, lr: float = 1e-3, batch_size: int = 256, standardize: bool = False, seed: int = 0,
    encoder: Any = None,
) -> float:
    """Held-out R^2 of an MLP head (ReLU, Adam) fitted to ``targets`` from fixed ``features`` for ``steps``.

    The head a learner puts on a frozen representation, trained as briefly as the learner trains it: where a
    ridge probe (which standardises) reads a value from phi, this says whether the head reads it in the
    learner's budget from phi's own scale (``standardize=False``, what the learner sees). Targets are
    standardised on the training rows so R^2 compares across features.

    With ``encoder`` (a torch module from ``features``' rows, e.g. SB3's ``NatureCNN`` on uint8 frames, scaled by
    1/255 as SB3 does) the encoder is trained with the head, end to end: the from-scratch learner's own V."""
    import torch as th

    x = np.asarray(features) if encoder is not None else np.asarray(features, dtype=np.float32)
    y = np.asarray(targets, dtype=np.float32).reshape(len(x), -1)
    test = np.asarray(test, dtype=bool)
    if (x.ndim != 2 and encoder is None) or len(x) != len(y) or test.shape != (len(x),):
        raise ValueError(f"features {x.shape}, targets {y.shape} and test {test.shape} must have the same rows")
    # integer rows (uint8 frames) are finite by type: no float-sized mask of every frame
    if not ((np.issubdtype(x.dtype, np.integer) or np.isfinite(x).all()) and np.isfinite(y).all()):
        raise ValueError("features and targets must be finite")
    if test.all() or not test.any() or steps <= 0:
        raise ValueError("the probe needs training and held-out rows and a positive step count")
    if standardize and encoder is None:
        mu, sd = feature_scale(x[~test])  # dead units floored, not scaled by 1e6
        x = ((x - mu) / sd).astype(np.float32)
    y = (y - y[~test].mean(0)) / (y[~test].std(0) + 1e-8)
    gen = th.Generator().manual_seed(seed)
    th.manual_seed(seed)
    layers: list[th.nn.Module] = []
    width = int(encoder.features_dim) if encoder is not None else x.shape[1]
    for h in hidden:
        layers += [th.nn.Linear(width, h), th.nn.ReLU()]
        width = h
    net = th.nn.Sequential(*layers, th.nn.Linear(width, y.shape[1]))
    if encoder is not None:
        net = th.nn.Sequential(encoder, net)
    opt = th.optim.Adam(net.parameters(), lr=lr)
    xt, yt = th.as_tensor(x), th.as_tensor(y)
    scale = 1.0 / 255.0 if encoder is not None and x.dtype == np.uint8 else 1.0

    def predict(rows: th.Tensor) -> th.Tensor:
        return net(xt[rows].float() * scale)

    train = th.as_tensor(np.flatnonzero(~test))
    for _ in range(steps):
        idx = train[th.randint(len(train), (batch_size,), generator=gen)]
        loss = ((predict(idx) - yt[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with th.no_grad():
        held = th.as_tensor(np.flatnonzero(test))
        resid = th.cat([predict(c) - yt[c] for c in th.split(held, 1024)]).numpy()
    return float(np.mean(1.0 - resid.var(0) / y[test].var(0)))


def advantage_weight_stats(
    advantages: np.ndarray, temperature: float, max_weight: float, marked: np.ndarray | None = None
) -> dict[str, float]:
    """What IQL's actor imitates: statistics of its weights exp(temperature * A), clipped at ``max_weight``.

    ``ess_fraction`` is the effective sample size (sum w)^2 / sum w^2 over the row count: 1 when every
    labelled action counts equally, near 1/n when a few dominate, so it says how much of the data the
    actor really learns from. ``marked`` (a boolean per row, e.g. the expert's transitions) adds
    ``marked_share``, their base rate, and ``marked_weight_share``, their share of the total weight: above
    the base rate when the advantages prefer those rows."""
    a = np.asarray(advantages, dtype=np.float64).ravel()
    if a.size == 0 or not np.isfinite(a).all():
        raise ValueError(f"advantages must be a non-empty finite array; got {a.size} values")
    if temperature < 0 or max_weight <= 0:
        raise ValueError(f"temperature must be >= 0 and max_weight > 0; got {temperature}, {max_weight}")
    w = np.minimum(np.exp(np.minimum(temperature * a, 700.0)), max_weight)
    q10, q50, q90 = np.quantile(a, [0.1, 0.5, 0.9])
    out = {
        "advantage_mean": float(a.mean()), "advantage_std": float(a.std()),
        "advantage_q10": float(q10), "advantage_q50": float(q50), "advantage_q90": float(q90),
        "weight_mean": float(w.mean()), "share_clipped": float((w >= max_weight).mean()),
        "ess_fraction": float(w.sum() ** 2 / (w.size * np.square(w).sum())),
    }
    if marked is not None:
        m = np.asarray(marked)
        if m.dtype != bool or m.shape != a.shape:
            raise ValueError(f"marked must be a boolean array of shape {a.shape}; got {m.dtype} {m.shape}")
        out["marked_share"] = float(m.mean())
        out["marked_weight_share"] = float(w[m].sum() / w.sum())
    return out


__all__ = [
    "advantage_weight_stats",
    "feature_scale",
    "feature_spread",
    "linear_probe_rel_error",
    "mlp_probe_r2",
    "rankdata",
    "spearman",
    "svd_features",
]
