"""Exact intention-conditioned value functions for goal-reaching intentions on a grid (float64 numpy).

Intention z means "reach cell z": P_z moves uniformly over the actions that decrease the BFS distance to z
and is absorbing at z. Two exact ICVF forms are provided:

- successor form (the paper's): V(s, s+, z) = M[z][s, s+] with M[z] = (I - gamma P_z)^-1, the expected
  discounted occupancy of s+ from s under P_z;
- hitting form (what the 0/-1 training loss fits): H[z, s, s+] = -(1 - E[gamma^T]) / (1 - gamma), T the
  hitting time of s+ from s under P_z (T = 0 if s == s+, E[gamma^T] = 0 if s+ is never reached).

They are linked by first-passage decomposition: E[gamma^T] = M[z][s, s+] / M[z][s+, s+].
"""

from __future__ import annotations

import numpy as np

from envs.gridworld.layout import GridLayout


def _check_gamma(gamma: float) -> float:
    """Discounts must lie in [0, 1) so every linear system below is invertible."""
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma!r}")
    return float(gamma)


def optimal_policy_matrices(layout: GridLayout) -> np.ndarray:
    """State-transition matrices P (n_z, n, n) of the optimal goal-reaching policies, one per goal cell z.

    P[z, s] is uniform over the successors of the actions that reduce the BFS distance to z; P[z, z] = e_z.
    """
    n = layout.n_states
    table, dist = layout.transition_table, layout.distances
    closer = dist[table] < dist[:, None, :]  # (s, a, z): action a from s moves closer to z
    count = closer.sum(axis=1, keepdims=True)  # (s, 1, z); >= 1 for s != z on a connected grid
    weights = np.divide(closer, count, out=np.zeros(closer.shape), where=count > 0)
    successor = np.eye(n)[table]  # (s, a, s')
    P = np.einsum("saz,sap->zsp", weights, successor)
    idx = np.arange(n)
    P[idx, idx, :] = np.eye(n)
    return P


def successor_icvf(layout: GridLayout, gamma: float) -> np.ndarray:
    """Successor-form ICVF M (n_z, n, n) with M[z] = (I - gamma P_z)^-1, so V(s, s+, z) = M[z][s, s+]."""
    gamma = _check_gamma(gamma)
    P = optimal_policy_matrices(layout)
    n = layout.n_states
    eye = np.eye(n)
    return np.linalg.solve(eye - gamma * P, np.broadcast_to(eye, P.shape))


def hitting_icvf(layout: GridLayout, gamma: float, method: str = "solve") -> np.ndarray:
    """Hitting-form ICVF H (n_z, n, n): H[z, s, s+] = -(1 - E[gamma^T]) / (1 - gamma), T the hitting time.

    `method="solve"` (the definition): for each (z, s+), h = E[gamma^T] over all s solves
    (I - gamma P_z with row s+ replaced by e_{s+}) h = e_{s+}, batched over s+ and looped over z.
    `method="successor"` (fast path): h[s] = M[z][s, s+] / M[z][s+, s+] from `successor_icvf`.
    """
    gamma = _check_gamma(gamma)
    n = layout.n_states
    if method == "successor":
        M = successor_icvf(layout, gamma)
        discount = M / np.diagonal(M, axis1=1, axis2=2)[:, None, :]
    elif method == "solve":
        P = optimal_policy_matrices(layout)
        eye = np.eye(n)
        idx = np.arange(n)
        rhs = eye[:, :, None]  # system k has right-hand side e_k
        discount = np.empty((n, n, n))
        for z in range(n):
            A = np.repeat((eye - gamma * P[z])[None], n, axis=0)  # A[k]: system for s+ = k
            A[idx, idx, :] = eye  # boundary condition h[k] = 1
            discount[z] = np.linalg.solve(A, rhs)[..., 0].T  # (s, s+)
    else:
        raise ValueError(f"method must be 'solve' or 'successor', got {method!r}")
    return -(1.0 - discount) / (1.0 - gamma)


def goal_values(layout: GridLayout, gamma: float, goals: np.ndarray | None = None) -> np.ndarray:
    """Optimal goal-reaching values V*_g(s) = -(1 - gamma^d(s, g)) / (1 - gamma), shape (n_goals, n).

    Equals `hitting_icvf(layout, gamma)[g, :, g]` since P_g reaches g in exactly d(s, g) steps; `goals`
    selects goal cell indices (default all cells).
    """
    gamma = _check_gamma(gamma)
    dist = layout.distances.T  # (g, s); symmetric on a grid, transposed for clarity
    if goals is not None:
        dist = dist[np.asarray(goals, dtype=np.int64)]
    return -(1.0 - gamma ** dist.astype(np.float64)) / (1.0 - gamma)
