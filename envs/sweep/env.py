"""SweepToTop: push three debris into the goal zone at the top of the arena (x-magical, rebuilt)."""

from __future__ import annotations

import math
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.sweep.embodiments import EMBODIMENTS, Embodiment
from envs.sweep.entities import SHAPE_RAD, SHAPE_TYPES, Debris, GoalZone, PhysicsParams
from envs.sweep.ids import EMBODIMENT_NAMES, OBS_TYPES, STATE_LAYOUTS, VARIANTS, VIEW_MODES
from envs.sweep.render import check_size
from envs.sweep.style import COLOR_NAMES
from envs.sweep.world import FPS, World

ROBOT_POSE = ((0.0, -0.6), 0.0)
DEMO_DEBRIS = ((-0.5, 0.0), (0.0, 0.0), (0.5, 0.0))
#: Goal box as (left, top, height, width): x in [-1.2, 1.2], y in [0.76, 1.16].
GOAL_LTHW = (-1.2, 1.16, 0.4, 2.4)
#: TestLayout: the debris share one y ~ U(LAYOUT_Y) and take distinct x from LAYOUT_XS.
LAYOUT_Y = (-0.1, 0.5)
LAYOUT_XS = np.arange(-0.8, 0.8, 4.0 * SHAPE_RAD)  # -0.8, -0.32, 0.16, 0.64
N_DEBRIS = 3
#: Normaliser of the state's distances: the diagonal of a 2 x 2 square.
D_MAX = 2.8284271247461903
#: Dense reward: a debris above this height counts as delivered (distance 0).
DENSE_DONE_Y = 0.88
DENSE_GOAL_Y = 1.0
#: `state_layout="shared"`: every body reports this many floats (the Gripper's native length).
SHARED_STATE_DIM = 17
#: `state_layout="shared"`: slot 16 of a stick, which has no fingers: the Gripper's value with its fingers
#: open (as at reset), so the slot means "open" for every body.
NO_FINGERS_OPENING = 1.0

_FLAGS: dict[str, frozenset[str]] = {
    "Demo": frozenset(),
    "TestLayout": frozenset({"layout"}),
    "TestShape": frozenset({"shape"}),
    "TestColor": frozenset({"color"}),
    "TestDynamics": frozenset({"dynamics"}),
    "TestAll": frozenset({"layout", "shape", "color", "dynamics"}),
}


def _canonical(value: str, valid: tuple[str, ...], what: str) -> str:
    """`value` matched case-insensitively against `valid`, else a ValueError listing them."""
    if isinstance(value, str):
        for name in valid:
            if value.lower() == name.lower():
                return name
    raise ValueError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")


def sample_layout(
    variant: str, rng: np.random.RandomState
) -> tuple[PhysicsParams, str, list[tuple[float, float]], list[str], list[str]]:
    """Draw (physics, goal colour, debris positions, shapes, colours) for `variant`.

    Draws happen in x-magical's order with its calls (forces, goal colour, y, x, shapes, colours) on a
    legacy `RandomState`, so a seed gives the layout that the original gives for the same seed.
    """
    flags = _FLAGS[variant]
    physics = PhysicsParams.sample(rng) if "dynamics" in flags else PhysicsParams()
    colors = np.array(COLOR_NAMES, dtype=object)
    goal_color = str(rng.choice(colors)) if "color" in flags else "red"
    positions = [tuple(p) for p in DEMO_DEBRIS]
    if "layout" in flags:
        y = float(rng.uniform(*LAYOUT_Y))
        xs = rng.choice(LAYOUT_XS, size=N_DEBRIS, replace=False)
        positions = [(float(x), y) for x in xs]
    shapes = (
        rng.choice(np.array(SHAPE_TYPES, dtype=object), size=N_DEBRIS).tolist()
        if "shape" in flags
        else ["square"] * N_DEBRIS
    )
    debris_colors = rng.choice(colors, size=N_DEBRIS).tolist() if "color" in flags else ["red"] * N_DEBRIS
    return physics, goal_color, positions, shapes, debris_colors


class SweepToTopEnv(gym.Env):
    """Sweep three debris into the goal zone at the top of the arena (x-magical's SweepToTop).

    A faithful rebuild of x-magical v0.0.4's SweepToTop on pymunk 7 and Gymnasium 1.x: same world
    (arena [-1.1, 1.1]^2 walled by four static segments, goal box x in [-1.2, 1.2], y in [0.76, 1.16]),
    same bodies, masses, joints, forces, timing (8 steps per simulated second, 10 substeps of 0.0125 s,
    10 solver iterations, collision slop 0.01) and construction order, so trajectories under a fixed
    action sequence follow the original's.

    ## Embodiments
    All non-holonomic, starting at (0, -0.6) facing +y: `Shortstick` (0.30 x 0.10 box), `Mediumstick`
    (0.60 x 0.10), `Longstick` (1.60 x 0.10) and `Gripper` (a disc of radius 0.2 with two motorised
    fingers, which start open).

    ## Action Space
    `Box(-1, 1, (2,), float32)` for the sticks, `(3,)` for the Gripper:

    | Num | Action | Effect |
    |-----|--------|--------|
    | 0 | forward speed | the control body moves at a0 along the heading; clipped to +-0.8 (0.1 units/step) |
    | 1 | turn | the control body is turned a1 rad ahead of the robot; clipped to +-1.5; saturates near 0.3 rad/step for a1 >= 0.1 (about 1 rad/s for the torque-limited Longstick) |
    | 2 | close (Gripper) | target opening clip(pi/8 - a2, 0, pi/8) per finger: a2 <= 0 open, a2 >= 0.39 closed (3-4 steps) |

    The action is read once per step and re-applied at every substep along the current heading. Values
    outside [-1, 1] are accepted and clipped as in the original (a0 to +-0.8, a1 to +-1.5, the finger
    target to [0, pi/8]), which acts as clipping to [-1, 1] would. An action of another shape, or one with
    NaN or infinite entries, raises a ValueError.

    ## Observation Space
    `obs_type="State"`: `Box(low, high, (16,), float32)` for the sticks and `(17,)` for the Gripper with
    `state_layout="native"` (the default, the original's vectors); `(17,)` for every body with
    `state_layout="shared"`, so one representation reads them all, each slot meaning the same:

    | Index | Observation | Bounds |
    |-------|-------------|--------|
    | 0-1 | robot (x, y) | [-1.1, 1.1] |
    | 2-7 | (x, y) of debris 0, 1, 2 | [-1.1, 1.1] |
    | 8-9 | cos, sin of the robot's angle (0 = facing +y) | [-1, 1] |
    | 10-12 | distance robot - debris i, / D_MAX (2 sqrt 2) | [0, 1.1] |
    | 13-15 | \\|1 - y\\| of debris i, / D_MAX | [0, 1] |
    | 16 | finger opening (1 open, 0 closed): the Gripper's; a stick's absent ("native") or 1.0 ("shared") | [0, 1] |

    Under `"shared"` a stick's slot 16 is the constant 1.0 (`NO_FINGERS_OPENING`), the Gripper's reading
    with its fingers open, as at reset: a body without fingers reads as open. The Gripper's vector is the
    same in both layouts.

    `obs_type="Pixels"`: `Box(0, 255, (H, W, 3), uint8)` RGB frames of size `render_size` (64 x 64 by
    default; 384 is the original's native size), `view_mode="Allo"` (the whole arena) or `"Ego"` (camera
    follows and turns with the robot, which sits at (0.5, 0.15) of the frame from the bottom left; the
    viewport is 2.244 units wide). Frames are drawn by `envs.sweep.render.render_scene` in x-magical's
    colours. State observations render nothing unless `render()` is called.

    ## Rewards
    Sparse (default): every step, the fraction of debris whose bounding box lies wholly inside the goal
    box, in {0, 1/3, 2/3, 1} (a square counts once its centre y >= ~0.87). Dense (`dense_reward=True`,
    the original's `use_dense_reward`): minus the mean over debris of |1 - y|, a debris above y = 0.88
    counting 0; in about [-2, 0]. `info["eval_score"]` is the sparse score after every step (and reset),
    so on the last step it is the episode's score, as in the original.

    ## Starting State
    Robot at (0, -0.6), angle 0, at rest, fingers open. Debris (squares, side 0.2127, angle 0):
    `Demo` at (-0.5, 0), (0, 0), (0.5, 0). `TestLayout`: one shared y ~ U(-0.1, 0.5) and three distinct x
    drawn from {-0.8, -0.32, 0.16, 0.64}. `TestShape`: each debris a square, pentagon, star or circle;
    `TestColor`: goal and debris colours from red, green, blue, yellow; `TestDynamics`: motor and friction
    forces drawn from x-magical's ranges; `TestAll`: all four. Layout draws use a legacy
    `np.random.RandomState(seed)` in the original's order, so `reset(seed=s)` gives the layout the original
    gives after `env.seed(s)`; later resets continue that stream (seeds >= 2**32 or None derive one from
    `self.np_random`).

    ## Episode End
    No termination (success does not end the episode). Truncation after 100 steps (50 for the
    Longstick): by the registered ids' TimeLimit, or by the class itself when built directly
    (`max_episode_steps="auto"`; pass an int to change it or None to switch it off).

    ## Arguments
    `embodiment` ("Gripper", "Shortstick", "Mediumstick", "Longstick"), `obs_type` ("State", "Pixels"),
    `view_mode` ("Allo", "Ego"), `variant` ("Demo", "TestLayout", "TestShape", "TestColor",
    "TestDynamics", "TestAll"), all case-insensitive; `dense_reward` (bool); `render_size` (int or
    (height, width), default 64: the pixel observation's and `render()`'s size); `render_mode`
    (None or "rgb_array"); `max_episode_steps` ("auto", int or None); `state_layout` ("native", the
    default: 16 floats for the sticks, 17 for the Gripper; or "shared": 17 for every body, slot 16 the
    Gripper's finger opening or 1.0 for a stick; case-insensitive; accepted and ignored with
    `obs_type="Pixels"`). All pass through `gymnasium.make(id, ...)`, e.g.
    `gymnasium.make("SweepToTop-Longstick-State-Allo-Demo-v0", state_layout="shared")`.

    ## Fidelity to x-magical, and deliberate deviations
    - Checked step by step against trajectories recorded from x-magical 0.0.4 (pymunk 5.6) under fixed
      action sequences: robot and debris poses, rewards and the step of the first reward agree to about
      1e-10 in every Demo run tried and in most TestLayout runs (driving straight ahead, the eval score of
      each of TestLayout seeds 0-99 is the original's). Contact-rich runs can drift apart (seen in 8 of 80
      TestLayout runs, 7 of them the Gripper's, and in TestShape layouts with a star): x-magical's contact
      order follows Chipmunk's shape hash ids (adding an invisible static shape changes its own
      trajectories that much), an order pymunk 7's Chipmunk does not reproduce.
    - The pupils' springs have no force limit: x-magical sets 0.001, which pymunk 5's Chipmunk ignores on
      springs and pymunk 7's honours; unlimited is what reproduces the original's motion.
    - Rendering is our own OpenCV rasteriser, drawn straight at the requested size. At 384 it draws like
      the original (no anti-aliasing, 2 px outlines; 99.6-99.9% of pixels equal to the original's frames);
      below 128 px frames are drawn at a power-of-two multiple and area-averaged (like the paper's resized
      frames); outlines scale with the size; circles are polygons within 0.0006 units of the circle
      (12-41 sides) rather than 100-gons.
    - The state space's bounds are the reachable ranges above (the original declared [-1, 1], which its
      own positions and distances exceed).
    - Scoring reads the debris shapes' cached bounding boxes against the goal box directly (the test the
      original's sensor query plus containment check reduces to); the sensor itself stays in the space.

    ## Version History
    - v0: the rebuild (x-magical v0.0.4 SweepToTop, pymunk 5.6 + gym 0.18 -> pymunk 7 + Gymnasium 1.x).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        embodiment: str = "Shortstick",
        obs_type: str = "State",
        view_mode: str = "Allo",
        variant: str = "Demo",
        dense_reward: bool = False,
        render_size: int | tuple[int, int] = 64,
        render_mode: str | None = None,
        max_episode_steps: int | Literal["auto"] | None = "auto",
        state_layout: str = "native",
    ) -> None:
        self.embodiment = _canonical(embodiment, EMBODIMENT_NAMES, "embodiment")
        self.obs_type = _canonical(obs_type, OBS_TYPES, "observation type")
        self.view_mode = _canonical(view_mode, VIEW_MODES, "view mode")
        self.variant = _canonical(variant, VARIANTS, "variant")
        self.state_layout = _canonical(state_layout, STATE_LAYOUTS, "state layout")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: None, 'rgb_array'")
        self.render_size = check_size(render_size)
        self.render_mode = render_mode
        self.dense_reward = bool(dense_reward)
        self._robot_cls: type[Embodiment] = EMBODIMENTS[self.embodiment]
        if max_episode_steps == "auto":
            max_episode_steps = self._robot_cls.EPISODE_STEPS
        if max_episode_steps is not None and (
            int(max_episode_steps) != max_episode_steps or max_episode_steps <= 0
        ):
            raise ValueError(
                f"max_episode_steps must be a positive int, 'auto' or None, got {max_episode_steps!r}"
            )
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self._view = self.view_mode.lower()

        dof = self._robot_cls.DOF
        self.action_space = spaces.Box(-1.0, 1.0, (dof,), dtype=np.float32)
        if self.obs_type == "State":
            n_extra = SHARED_STATE_DIM - 16 if self.state_layout == "shared" else dof - 2
            low = [-1.1] * 8 + [-1.0] * 2 + [0.0] * 6 + [0.0] * n_extra
            high = [1.1] * 8 + [1.0] * 2 + [1.1] * 3 + [1.0] * 3 + [1.0] * n_extra
            self.observation_space = spaces.Box(
                np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32
            )
        else:
            self.observation_space = spaces.Box(0, 255, (*self.render_size, 3), dtype=np.uint8)

        self._world: World | None = None
        self._layout_rng: np.random.RandomState | None = None
        self._steps = 0
        self._last_frame: np.ndarray | None = None

    # -- the task ------------------------------------------------------------------------------
    @property
    def world(self) -> World:
        """The current episode's world (after `reset`)."""
        if self._world is None:
            raise RuntimeError("call reset() first")
        return self._world

    def _build_world(self) -> World:
        physics, goal_color, positions, shapes, colors = sample_layout(self.variant, self._layout_rng)
        goal = GoalZone(*GOAL_LTHW, color=goal_color)
        debris = [
            Debris(shape, color, pos, 0.0, group=1000 + i)
            for i, (pos, shape, color) in enumerate(zip(positions, shapes, colors, strict=True))
        ]
        (x, y), angle = ROBOT_POSE
        return World(self._robot_cls(position=(x, y), angle=angle), debris, goal, physics)

    def score(self) -> float:
        """Fraction of debris wholly inside the goal zone (the sparse reward and eval score)."""
        return self.world.debris_in_goal() / N_DEBRIS

    def _dense(self) -> float:
        dists = []
        for d in self.world.debris:
            y = d.body.position.y
            dists.append(0.0 if y > DENSE_DONE_Y else abs(y - DENSE_GOAL_Y))
        return -sum(dists) / len(dists)

    def state(self) -> np.ndarray:
        """The state vector described in the class docstring (float32)."""
        world = self.world
        rx, ry, ra = world.robot.pose
        pos, to_robot, to_goal = [], [], []
        for dx, dy in world.debris_positions():
            pos += [dx, dy]
            ex, ey = rx - dx, ry - dy
            to_robot.append(math.sqrt(ex * ex + ey * ey) / D_MAX)
            to_goal.append(abs(dy - DENSE_GOAL_Y) / D_MAX)
        extra = world.robot.state_extra()
        if self.state_layout == "shared" and not extra:
            extra = [NO_FINGERS_OPENING]  # a stick: no fingers, reported as open
        values = [rx, ry, *pos, math.cos(ra), math.sin(ra), *to_robot, *to_goal, *extra]
        return np.array(values, dtype=np.float32)

    def _observe(self) -> np.ndarray:
        if self.obs_type == "State":
            self._last_frame = None
            return self.state()
        frame = self.world.render(self.render_size, self._view)
        self._last_frame = frame
        return frame

    def _check_action(self, action: Any) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be numeric, got {action!r}") from None
        dof = self.action_space.shape[0]
        if a.shape != (dof,):
            raise ValueError(f"action for {self.embodiment} must have shape ({dof},), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return a

    # -- Gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None and 0 <= seed < 2**32:
            self._layout_rng = np.random.RandomState(seed)
        elif seed is not None or self._layout_rng is None:
            self._layout_rng = np.random.RandomState(int(self.np_random.integers(2**32)))
        self._world = self._build_world()
        self._steps = 0
        return self._observe(), {"eval_score": self.score()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = self._check_action(action)
        world = self.world
        world.step(a)
        self._steps += 1
        score = self.score()
        reward = self._dense() if self.dense_reward else score
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        return self._observe(), float(reward), False, truncated, {"eval_score": score}

    def render(self) -> np.ndarray | None:
        """An RGB frame of size `render_size` in the env's view (None unless render_mode="rgb_array")."""
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without render_mode; create the env with render_mode="rgb_array"'
            )
            return None
        if self._last_frame is not None:
            return self._last_frame.copy()
        return self.world.render(self.render_size, self._view)

    def close(self) -> None:
        self._world = None
        self._last_frame = None
