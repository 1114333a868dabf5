"""Scripted experts for SweepToTop that read the env's true state (for demonstrations), plus noisy
and random policies for a mix of optimal and suboptimal data.

`SweepExpert(env)` plans an order of debris groups at the start of each episode (the sticks push
neighbours side by side where the body is wide enough; the Longstick sweeps all three in one pass)
and then, every step, drives below the next group, faces +y and pushes it up through the goal line.
The Gripper pushes with its open fingers, which keep the debris centred. The expert is reactive: it
reads the world each step (`env.unwrapped.world`), so it recovers from disturbances such as noise.
Mean TestLayout eval score over seeds 0-99: Mediumstick and Longstick 1.0, Shortstick ~0.85,
Gripper ~0.71 (these two run out of time for the third debris: each lateral move costs two turns).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

#: A debris counts as delivered above this height (it is scored from about 0.866).
DONE_Y = 0.9
#: Half the side of a debris square.
DEBRIS_HALF = 0.1064
#: Per embodiment: (front of the pusher ahead of the body centre, half width of the pushing face,
#: how far below the debris to line up, the body height at which a push ends, max group size).
PUSHER: dict[str, tuple[float, float, float, float, int]] = {
    "Shortstick": (0.05, 0.15, 0.12, 0.8, 1),
    "Mediumstick": (0.05, 0.30, 0.12, 0.8, 2),
    "Longstick": (0.05, 0.80, 0.12, 0.8, 3),
    "Gripper": (0.20, 0.20, 0.25, 0.68, 1),
}
MAX_SPEED = 0.8
SPEED_PER_STEP = 0.1 / MAX_SPEED  # units moved per step per unit of a0
Policy = Callable[[np.ndarray], np.ndarray]


def _wrap(angle: float) -> float:
    """`angle` wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _heading_to(dx: float, dy: float) -> float:
    """Body angle that faces (dx, dy) (angle 0 faces +y)."""
    return math.atan2(-dx, dy)


def _seg_dist(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    """Distance from point p to segment ab."""
    ax, ay = a
    bx, by = b
    vx, vy = bx - ax, by - ay
    n2 = vx * vx + vy * vy
    t = 0.0 if n2 == 0 else min(max(((p[0] - ax) * vx + (p[1] - ay) * vy) / n2, 0.0), 1.0)
    return math.hypot(p[0] - ax - t * vx, p[1] - ay - t * vy)


class SweepExpert:
    """Scripted expert for any SweepToTop embodiment; `act()` (or calling it) gives the next action."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env.unwrapped
        self.embodiment: str = self.env.embodiment
        front, half_width, gap, push_end, group = PUSHER[self.embodiment]
        self.front, self.half_width, self.gap = front, half_width, gap
        self.push_end, self.max_group = push_end, group
        #: Farthest point of the robot from its centre (fingers included).
        self.reach = 0.4 if self.embodiment == "Gripper" else half_width
        self.dof = int(self.env.action_space.shape[0])
        self._world: Any = None
        self._groups: list[list[int]] = []
        self._pushing = False
        self._reverse: bool | None = None
        self._waypoint: tuple[float, float] | None = None

    # -- planning ------------------------------------------------------------------------------
    def _debris_xy(self) -> list[tuple[float, float]]:
        return [(float(d.body.position.x), float(d.body.position.y)) for d in self._world.debris]

    def _plan(self) -> None:
        """Group neighbouring debris the pusher can take together and order the groups."""
        xy = self._debris_xy()
        order = sorted(range(len(xy)), key=lambda i: xy[i][0])
        groups: list[list[int]] = []
        for i in order:
            last = groups[-1] if groups else None
            if (
                last is not None
                and len(last) < self.max_group
                and xy[i][0] - xy[last[0]][0] <= 2.0 * self.half_width + 2.0 * DEBRIS_HALF * 0.9
            ):
                last.append(i)
            else:
                groups.append([i])
        rx = float(self._world.robot.body.position.x)

        def cost(perm: Sequence[list[int]]) -> float:
            xs = [sum(xy[i][0] for i in g) / len(g) for g in perm]
            return abs(xs[0] - rx) + sum(abs(b - a) for a, b in itertools.pairwise(xs))

        self._groups = list(min(itertools.permutations(groups), key=cost))
        self._pushing = False
        self._reverse = None
        self._waypoint = None

    # -- control primitives --------------------------------------------------------------------
    def _turn(self, err: float) -> float:
        return float(np.clip(0.1 * err, -1.5, 1.5))

    def _goto(self, target: tuple[float, float], tol: float = 0.03) -> tuple[float, float] | None:
        """(speed, turn) towards `target`, forwards or backwards; None once there."""
        x, y, a = self._world.robot.pose
        dx, dy = target[0] - x, target[1] - y
        dist = math.hypot(dx, dy)
        if dist < tol:
            self._reverse = None
            return None
        fwd = _wrap(_heading_to(dx, dy) - a)
        back = _wrap(fwd + math.pi)
        if self._reverse is None or dist < 0.15:
            self._reverse = abs(back) < abs(fwd)
        err = back if self._reverse else fwd
        if dist < 0.08 and abs(err) > 0.5:  # close enough: not worth turning round for
            self._reverse = None
            return None
        speed = 0.0 if abs(err) > 0.9 else min(MAX_SPEED, dist / SPEED_PER_STEP) * math.cos(err)
        return (-speed if self._reverse else speed), self._turn(err)

    def _action(self, speed: float, turn: float, close: float = -1.0) -> np.ndarray:
        act = [float(np.clip(speed, -1.0, 1.0)), float(np.clip(turn, -1.0, 1.0))]
        if self.dof == 3:
            act.append(close)
        return np.array(act, dtype=np.float32)

    # -- the policy ----------------------------------------------------------------------------
    def act(self, obs: np.ndarray | None = None) -> np.ndarray:
        """Next action from the env's true state (`obs` is ignored)."""
        world = self.env.world
        if world is not self._world:
            self._world = world
            self._plan()
        xy = self._debris_xy()
        while self._groups and all(xy[i][1] >= DONE_Y for i in self._groups[0]):
            self._groups.pop(0)
            self._pushing = False
            self._reverse = None
            self._waypoint = None
        if not self._groups:
            return self._action(0.0, 0.0)
        group = [i for i in self._groups[0] if xy[i][1] < DONE_Y]
        gx = 0.5 * (min(xy[i][0] for i in group) + max(xy[i][0] for i in group))
        gy = min(xy[i][1] for i in group)
        x, y, a = self._world.robot.pose
        if self.embodiment == "Longstick":
            # Too slow to turn for manoeuvres: drift under the group's centre while sweeping up.
            desired = _heading_to(float(np.clip(1.5 * (gx - x), -0.15, 0.15)), 1.0)
            return self._action(MAX_SPEED, self._turn(_wrap(desired - a)))
        if self._pushing:
            # Lost the group (it slid off)? Go round again.
            if gy < y - 0.05 or abs(gx - x) > self.half_width + DEBRIS_HALF or y >= self.push_end + 0.1:
                self._pushing = False
            else:
                desired = _heading_to(float(np.clip(2.0 * (gx - x), -0.35, 0.35)), 1.0)
                return self._action(MAX_SPEED, self._turn(_wrap(desired - a)))
        # Line up low enough that turning on the spot clears the debris row.
        approach = (gx, gy - DEBRIS_HALF - max(self.front + self.gap, self.reach + 0.02))
        if self._waypoint is None:
            others = [xy[i] for g in self._groups for i in g if xy[i][1] < DONE_Y]
            clear = self.reach + DEBRIS_HALF * 1.2 + 0.02
            blocked = any(_seg_dist(p, (x, y), approach) < clear for p in others)
            self._waypoint = (x, approach[1]) if blocked and y > approach[1] + 0.05 else approach
        move = self._goto(self._waypoint)
        if move is not None:
            return self._action(*move)
        if self._waypoint != approach:
            self._waypoint = approach
            move = self._goto(approach)
            if move is not None:
                return self._action(*move)
        err = _wrap(-a)
        if abs(err) > 0.08:
            return self._action(0.0, self._turn(err))
        self._pushing = True
        return self._action(MAX_SPEED, self._turn(err))

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        return self.act(obs)


def expert_policy(env: gym.Env) -> Policy:
    """The scripted expert for `env` as a callable obs -> action."""
    return SweepExpert(env)


class NoisyExpert:
    """The expert with Gaussian action noise (`noise_std`) and random pauses (`pause_prob`)."""

    def __init__(
        self, env: gym.Env, noise_std: float = 0.3, pause_prob: float = 0.1, seed: int | None = None
    ) -> None:
        self.expert = SweepExpert(env)
        self.space = env.action_space
        self.noise_std, self.pause_prob = float(noise_std), float(pause_prob)
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray | None = None) -> np.ndarray:
        """A perturbed expert action, clipped to the action space."""
        action = self.expert.act(obs)
        if self.rng.random() < self.pause_prob:
            action = np.zeros_like(action)
            if action.shape[0] == 3:
                action[2] = -1.0  # pausing keeps the fingers open
        action = action + self.rng.normal(0.0, self.noise_std, action.shape).astype(np.float32)
        return np.clip(action, self.space.low, self.space.high).astype(np.float32)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        return self.act(obs)


class RandomPolicy:
    """Uniformly random actions from the action space."""

    def __init__(self, env: gym.Env, seed: int | None = None) -> None:
        self.space = env.action_space
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray | None = None) -> np.ndarray:
        """A uniform sample from the action space."""
        low, high = self.space.low, self.space.high
        return self.rng.uniform(low, high).astype(np.float32)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        return self.act(obs)
