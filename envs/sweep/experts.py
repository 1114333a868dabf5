"""Scripted experts for SweepToTop that read the env's true state (for demonstrations), plus noisy
and random policies for a mix of optimal and suboptimal data.

`SweepExpert(env)` has two strategies. The bodies that push one debris at a time (Gripper,
Shortstick) plan: at the start of an episode they pick the order of the debris, and for each debris a
push direction (up to 0.7 rad either side of straight up, never into a wall or the column of another
debris) and a route to the point behind it: a few waypoints, each driven forwards or backwards,
chosen by a turn-aware cost in steps (0.1 units and 0.3 rad per step) among the routes that keep the
body clear of the walls and of the other debris. After each delivery they back straight off before
turning, so as not to knock the delivered debris out of the goal. The wide sticks group neighbours
side by side (Mediumstick two, Longstick all three) and push each group straight up; the Longstick,
too slow to turn for manoeuvres, sweeps everything in one pass.
The expert is reactive: it reads the world every step (`env.unwrapped.world`) and re-plans when the
debris it is after has moved, so it recovers from disturbances such as action noise.
Mean TestLayout eval score over seeds 0-99 (and 100-199): Gripper 0.997 (0.997), Shortstick 0.983
(0.987), Mediumstick 1.0, Longstick 1.0.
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
#: Bodies that push one debris at a time along a planned route: (centre-to-debris distance when
#: pushing, extra run-up behind the debris, body radius for clearance, reach ahead of the centre,
#: half width, min x distance between the delivered spot and another debris' column).
ROUTED: dict[str, tuple[float, float, float, float, float, float]] = {
    "Gripper": (0.31, 0.25, 0.21, 0.4, 0.2, 0.3),
    "Shortstick": (0.156, 0.12, 0.16, 0.05, 0.15, 0.35),
}
#: Candidate push directions (rad from straight up).
PUSH_ANGLES = tuple(float(a) for a in np.linspace(-0.7, 0.7, 11))
#: A routed push ends when the debris centre reaches this height.
PUSH_TO = 0.93
#: Units and radians the body covers per step at full speed / turn (the planner's cost model).
STEP_LEN, TURN_PER_STEP = 0.1, 0.3
#: Distance backed straight off after a delivery, before any turn.
BACK_OFF = 0.2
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
        self.routed = self.embodiment in ROUTED
        if self.routed:
            self.contact, self.run_up, self.radius, self.front_reach, self.side, self.sep = ROUTED[
                self.embodiment
            ]
        self._order: list[int] = []
        self._delivered: list[float] = []
        self._target: int | None = None
        self._route: list[tuple[float, float]] = []
        self._backwards: list[bool] = []
        self._psi = 0.0
        self._stand_off = 0.0
        self._planned_at: tuple[float, float] = (0.0, 0.0)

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

    # -- routed pushing (Gripper, Shortstick) -----------------------------------------------------
    def _inside(self, q: tuple[float, float], heading: float) -> bool:
        """Whether the body at `q` facing `heading` keeps its front and sides off the walls."""
        hx, hy = -math.sin(heading), math.cos(heading)
        f, w = self.front_reach, self.side
        points = (
            (q[0] + hx * f, q[1] + hy * f),
            (q[0] - hy * w, q[1] + hx * w),
            (q[0] + hy * w, q[1] - hx * w),
        )
        return all(abs(px) <= 1.07 and abs(py) <= 1.07 for px, py in points)

    def _route_cost(
        self, pose: tuple[float, float, float], route: list[tuple[float, float]], psi: float
    ) -> tuple[float, tuple[bool, ...]]:
        """Steps to drive `route` and face `psi`, with the cheapest forward/backward choice per leg."""
        legs = []  # per leg that moves: (length, heading forwards, heading backwards, allowed fwd, allowed back)
        moves = []
        px, py = pose[0], pose[1]
        for qx, qy in route:
            length = math.hypot(qx - px, qy - py)
            moves.append(length >= 0.04)
            if length >= 0.04:
                h = _heading_to(qx - px, qy - py)
                hb = _wrap(h + math.pi)
                legs.append((length, h, hb, self._inside((qx, qy), h), self._inside((qx, qy), hb)))
            px, py = qx, qy
        best: tuple[float, tuple[bool, ...]] = (math.inf, (False,) * len(legs))
        for backwards in itertools.product((False, True), repeat=len(legs)):
            cost, heading = 0.0, pose[2]
            for (length, hf, hb, ok_f, ok_b), back in zip(legs, backwards, strict=True):
                if not (ok_b if back else ok_f):
                    cost = math.inf
                    break
                h = hb if back else hf
                cost += max(0.0, abs(_wrap(h - heading)) - 0.15) / TURN_PER_STEP + length / STEP_LEN
                heading = h
            cost += abs(_wrap(psi - heading)) / TURN_PER_STEP
            if cost < best[0]:
                best = (cost, backwards)
        # A leg too short to drive is skipped by `_drive` whatever its flag says.
        moving = iter(best[1])
        flags = [next(moving) if m else False for m in moves]
        return best[0], tuple(flags)

    def _leg_clear(
        self,
        p: tuple[float, float],
        q: tuple[float, float],
        target: tuple[float, float],
        last: bool,
        others: list[tuple[float, float]],
        stand_off: float,
    ) -> bool:
        """Whether a leg keeps clear of the other debris, and of the target except on the final run-in."""
        clear = self.radius + DEBRIS_HALF * 1.42 + 0.02
        if any(_seg_dist(o, p, q) < clear for o in others):
            return False
        if last:  # the final 0.12 of the run-in may come as close as the stand-off point itself
            length = math.hypot(q[0] - p[0], q[1] - p[1])
            f = max(0.0, 1.0 - 0.12 / max(length, 1e-6))
            q = (p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]))
        return _seg_dist(target, p, q) >= min(clear, stand_off - 0.03)

    def _plan_push(
        self,
        pose: tuple[float, float, float],
        target: tuple[float, float],
        others: list[tuple[float, float]],
        delivered: list[float],
        coarse: bool = False,
    ) -> tuple[float, float, list[tuple[float, float]], list[bool], tuple[float, float, float], float]:
        """Cheapest (cost, push angle, route, backwards flags, pose after the push, stand-off) for `target`.

        `coarse` searches every other push angle and half the waypoint heights (to rank delivery orders).
        Candidates are tried in order of a lower bound on their cost (distance only, no turns), so the
        collision checks and the turn-aware cost run only for those that can still win.
        """
        dx, dy = target
        x, y, a = pose
        prefix: list[tuple[float, float]] = []
        if y > 0.35:  # just delivered: back straight off first
            x, y = x + math.sin(a) * BACK_OFF, y - math.cos(a) * BACK_OFF
            prefix = [(x, y)]
        d = self.contact + self.run_up
        candidates = []  # (lower bound, index, psi, route, push steps, stand-off)
        for psi in PUSH_ANGLES[::2] if coarse else PUSH_ANGLES:
            hx, hy = -math.sin(psi), math.cos(psi)
            end_x = dx + hx * (PUSH_TO - dy) / hy
            if abs(end_x) > 0.85 or any(abs(end_x - o[0]) < self.sep for o in others):
                continue
            if any(abs(end_x - ox) < self.sep for ox in delivered):
                continue
            behind = (dx - hx * d, dy - hy * d)
            if behind[1] < -1.0 or abs(behind[0]) > 0.9:
                continue
            routes = [[behind]]
            for wy in np.linspace(min(y, dy + 0.2), dy - d - 0.3, 3 if coarse else 6).tolist():
                for wx in (x, 0.5 * (x + behind[0]), dx - 0.42, dx + 0.42):
                    if abs(wx) < 0.95:
                        routes.append([(wx, wy), behind])
            if abs(hx) > 0.05 and d < (dx - x) / hx < 1.2:  # join the push line straight below/above
                join = (x, dy - hy * (dx - x) / hx)
                if join[1] > -1.0:
                    routes.append([join])
            for route in routes:
                start = route[-1]
                stand_off = math.hypot(start[0] - dx, start[1] - dy)
                push = ((PUSH_TO - dy) / hy + stand_off - self.contact) / STEP_LEN
                legs = list(itertools.pairwise([(x, y), *route]))
                travel = sum(math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in legs)
                # The last leg arrives facing along it (either way round) and must then turn to psi.
                p, q = legs[-1]
                if math.hypot(q[0] - p[0], q[1] - p[1]) >= 0.04:
                    h = _heading_to(q[0] - p[0], q[1] - p[1])
                    travel += (
                        min(abs(_wrap(psi - h)), abs(_wrap(psi - h - math.pi))) * STEP_LEN / TURN_PER_STEP
                    )
                candidates.append(
                    (push + travel / STEP_LEN, len(candidates), psi, route, push, stand_off, end_x)
                )
        candidates.sort()
        best = None
        for bound, _, psi, route, push, stand_off, end_x in candidates:
            if best is not None and bound >= best[0]:
                break
            points = [(x, y), *route]
            if not all(
                self._leg_clear(p, q, target, i == len(route) - 1, others, stand_off)
                for i, (p, q) in enumerate(itertools.pairwise(points))
            ):
                continue
            cost, backwards = self._route_cost(pose, prefix + route, psi)
            if not math.isfinite(cost):
                continue
            cost += push
            if best is None or cost < best[0]:
                hx, hy = -math.sin(psi), math.cos(psi)
                after = (end_x - hx * self.contact, PUSH_TO - hy * self.contact, psi)
                best = (cost, psi, prefix + route, list(backwards), after, stand_off)
        if best is None:  # boxed in: go round below the row and push straight up
            route = [*prefix, (x, dy - d - 0.3), (dx, dy - d - 0.3), (dx, dy - d)]
            cost, backwards = self._route_cost(pose, route, 0.0)
            best = (cost + 20.0, 0.0, route, list(backwards), (dx, PUSH_TO - self.contact, 0.0), d)
        return best

    def _plan_order(self) -> None:
        """The delivery order with the least planned cost over all permutations (coarse plans rank them)."""
        xy = self._debris_xy()
        best: tuple[float, list[int]] | None = None
        # A push's plan depends only on the debris delivered before it (in order) and the set left after it.
        memo: dict[tuple[int, ...], tuple[float, tuple[float, float, float], list[float]]] = {}
        for perm in itertools.permutations(range(len(xy))):
            total, pose, delivered = 0.0, self._world.robot.pose, []
            for k, i in enumerate(perm):
                key = perm[: k + 1]
                if key not in memo:
                    cost, psi, _, _, after, _ = self._plan_push(
                        pose, xy[i], [xy[j] for j in perm[k + 1 :]], delivered, coarse=True
                    )
                    memo[key] = (cost, after, [*delivered, after[0] - math.sin(psi) * self.contact])
                cost, pose, delivered = memo[key]
                total += cost
                if best is not None and total >= best[0]:
                    break
            if best is None or total < best[0]:
                best = (total, list(perm))
        assert best is not None
        self._order = best[1]
        self._target = None

    def _plan_target(self, i: int, xy: list[tuple[float, float]]) -> None:
        """Plan the route and push for debris `i` from the current pose."""
        others = [xy[j] for j in self._order[1:]]
        _, self._psi, self._route, self._backwards, _, self._stand_off = self._plan_push(
            self._world.robot.pose, xy[i], others, self._delivered
        )
        self._target, self._planned_at, self._pushing = i, xy[i], False

    def _drive(self, target: tuple[float, float], backwards: bool) -> tuple[float, float] | None:
        """(speed, turn) along one leg, in the planned direction; None once there."""
        x, y, a = self._world.robot.pose
        dx, dy = target[0] - x, target[1] - y
        dist = math.hypot(dx, dy)
        if dist < 0.04:
            return None
        err = _wrap(_heading_to(dx, dy) - a + (math.pi if backwards else 0.0))
        if dist < 0.1 and abs(err) > 0.6:  # close enough: not worth turning round for
            return None
        speed = 0.0 if abs(err) > 1.0 else min(MAX_SPEED, dist / SPEED_PER_STEP) * math.cos(err) ** 2
        return (-speed if backwards else speed), float(np.clip(0.15 * err, -1.5, 1.5))

    def _act_routed(self) -> np.ndarray:
        """One step of the routed strategy: follow the route, turn to the push angle, push."""
        xy = self._debris_xy()
        self._order = [i for i in self._order if xy[i][1] < PUSH_TO]
        self._delivered = [xy[j][0] for j in range(len(xy)) if j not in self._order]
        if not self._order:
            return self._action(-MAX_SPEED, 0.0)  # back out of the goal
        i = self._order[0]
        dx, dy = xy[i]
        moved = math.hypot(dx - self._planned_at[0], dy - self._planned_at[1]) > 0.08
        if self._target != i or (moved and not self._pushing):
            self._plan_target(i, xy)
        x, y, a = self._world.robot.pose
        if self._pushing:
            ahead = -(dx - x) * math.sin(a) + (dy - y) * math.cos(a)
            if ahead < 0.0 or math.hypot(dx - x, dy - y) > self._stand_off + 0.15:
                self._plan_target(i, xy)  # lost it: plan again from here
            else:
                # Face the debris, leaning back towards the planned push line.
                to_debris = _heading_to(dx - x, dy - y)
                desired = to_debris - 0.3 * _wrap(to_debris - self._psi)
                return self._action(MAX_SPEED, float(np.clip(0.15 * _wrap(desired - a), -1.5, 1.5)))
        while self._route:
            move = self._drive(self._route[0], self._backwards[0])
            if move is not None:
                return self._action(*move)
            self._route.pop(0)
            self._backwards.pop(0)
        err = _wrap(self._psi - a)
        if abs(err) > 0.12:
            return self._action(0.0, float(np.clip(0.15 * err, -1.5, 1.5)))
        self._pushing = True
        return self._action(MAX_SPEED, float(np.clip(0.15 * err, -1.5, 1.5)))

    # -- the policy ----------------------------------------------------------------------------
    def act(self, obs: np.ndarray | None = None) -> np.ndarray:
        """Next action from the env's true state (`obs` is ignored)."""
        world = self.env.world
        if world is not self._world:
            self._world = world
            if self.routed:
                self._plan_order()
            else:
                self._plan()
        if self.routed:
            return self._act_routed()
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
    """An expert with Gaussian action noise (`noise_std`) and random pauses (`pause_prob`).

    `expert` is the policy perturbed: "planner" (`SweepExpert`, the default) or "reactive" (`ReactiveExpert`).
    """

    def __init__(
        self,
        env: gym.Env,
        noise_std: float = 0.3,
        pause_prob: float = 0.1,
        seed: int | None = None,
        expert: str = "planner",
    ) -> None:
        if expert not in ("planner", "reactive"):
            raise ValueError(f"unknown expert {expert!r}; valid: 'planner', 'reactive'")
        self.expert = SweepExpert(env) if expert == "planner" else ReactiveExpert(env)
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


#: Memoryless expert, per embodiment: (distance below the debris to line up at, body radius for clearance).
REACTIVE: dict[str, tuple[float, float]] = {
    "Gripper": (0.52, 0.21),
    "Shortstick": (0.35, 0.16),
}
#: Turn commands beyond this have no further effect (the turn rate saturates near a1 = 0.06).
TURN_CAP = 0.1


class ReactiveExpert:
    """A memoryless scripted expert: its action is a fixed, mostly smooth function of the current state.

    `SweepExpert` plans a delivery order and a route at reset and keeps them as hidden state, so the
    same state can carry opposite actions (forwards in one episode, backwards in another) and a
    network cloning it averages them towards standing still. This expert re-decides everything from
    the state each step: the target is the undelivered debris nearest in x, it backs straight off a
    delivered debris, lines up a fixed distance below the target (going down first when the direct
    line would hit a debris), turns to face it and pushes it up. Speeds taper smoothly with the
    heading error and turn commands stop at `TURN_CAP`, past which the turn rate no longer changes, so
    the labels carry no jumps that make no difference to the motion. Gripper and Shortstick only.
    """

    def __init__(self, env: gym.Env, gain: float = 0.25) -> None:
        self.env = env.unwrapped
        self.embodiment: str = self.env.embodiment
        if self.embodiment not in REACTIVE:
            raise ValueError(f"ReactiveExpert supports {sorted(REACTIVE)}, not {self.embodiment!r}")
        self.approach, self.radius = REACTIVE[self.embodiment]
        self.gain = float(gain)
        self.dof = int(self.env.action_space.shape[0])

    def _action(self, speed: float, turn: float) -> np.ndarray:
        act = [float(np.clip(speed, -1.0, 1.0)), float(np.clip(turn, -TURN_CAP, TURN_CAP))]
        if self.dof == 3:
            act.append(-1.0)  # fingers open: the open fingers cup the debris
        return np.array(act, dtype=np.float32)

    def act(self, obs: np.ndarray | None = None) -> np.ndarray:
        """Next action from the env's true state (`obs` is ignored)."""
        world = self.env.world
        x, y, a = world.robot.pose
        xy = [(float(p[0]), float(p[1])) for p in world.debris_positions()]
        left = [i for i, p in enumerate(xy) if p[1] < PUSH_TO]
        if not left:
            return self._action(-MAX_SPEED, 0.0)  # back out of the goal
        for j in range(len(xy)):  # back straight off a delivered debris before turning
            if j not in left and y > 0.35 and math.hypot(xy[j][0] - x, xy[j][1] - y) < 0.45 and abs(_wrap(a)) < 0.6:
                return self._action(-MAX_SPEED, 0.0)
        i = min(left, key=lambda k: abs(xy[k][0] - x) + 0.5 * max(0.0, y - xy[k][1]))
        dx, dy = xy[i]
        ahead = -(dx - x) * math.sin(a) + (dy - y) * math.cos(a)
        lateral = (dx - x) * math.cos(a) + (dy - y) * math.sin(a)
        to_debris = _heading_to(dx - x, dy - y)
        tol = 0.07 + 0.1 * max(0.0, self.approach - ahead)
        if (
            0.2 * (self.radius / 0.21) < ahead < self.approach + 0.1
            and abs(lateral) < tol
            and abs(_wrap(to_debris - a)) < 0.35
            and abs(dx - x) < 0.15
        ):  # pushing: face the debris, leaning back towards straight up
            err = _wrap(to_debris - 0.3 * _wrap(to_debris) - a)
            return self._action(MAX_SPEED * max(0.0, math.cos(err)) ** 2, self.gain * err)
        spot = (dx, dy - self.approach)
        others = [xy[k] for k in left if k != i]
        clear = self.radius + DEBRIS_HALF * 1.42 + 0.02
        blocked = any(_seg_dist(o, (x, y), spot) < clear for o in others) or _seg_dist(
            (dx, dy), (x, y), spot
        ) < min(clear, self.approach - 0.03)
        target = (x, spot[1]) if blocked and y > spot[1] + 0.05 else spot
        tx, ty = target[0] - x, target[1] - y
        dist = math.hypot(tx, ty)
        if target == spot and dist < 0.1:  # lined up: turn to the debris, speeding up as the error shrinks
            err = _wrap(to_debris - a)
            return self._action(MAX_SPEED * max(0.0, math.cos(min(4.0 * abs(err), math.pi / 2))) ** 2, self.gain * err)
        fwd = _wrap(_heading_to(tx, ty) - a)
        back = _wrap(fwd + math.pi)
        reverse = abs(back) < abs(fwd)
        err = back if reverse else fwd
        speed = min(MAX_SPEED, dist / 0.125) * max(0.0, math.cos(err)) ** 4
        return self._action(-speed if reverse else speed, self.gain * err)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        return self.act(obs)
