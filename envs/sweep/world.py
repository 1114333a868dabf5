"""The sweep world: a pymunk space holding the arena, a goal zone, debris and one robot.

It knows physics and timing only (8 env steps per simulated second, 10 substeps each, 10 solver
iterations, collision slop 0.01); what counts as success and what an agent observes is the task's
business (`envs.sweep.env`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk as pm

from envs.sweep.embodiments import Embodiment
from envs.sweep.entities import Arena, Debris, GoalZone, PhysicsParams
from envs.sweep.render import Geometry, Layer, Scene

FPS = 8
SUBSTEPS = 10
DT = 1.0 / FPS / SUBSTEPS
SOLVER_ITERATIONS = 10
COLLISION_SLOP = 0.01


class World:
    """One episode's physical world, built in x-magical's order (arena, goal, debris, robot).

    The order fixes Chipmunk's body, joint and shape order, and with it the solver's order of
    operations; rebuilding it anew for each episode makes every episode start from the same state.
    """

    def __init__(
        self,
        robot: Embodiment,
        debris: Sequence[Debris],
        goal: GoalZone,
        physics: PhysicsParams | None = None,
        arena: Arena | None = None,
    ) -> None:
        self.physics = physics if physics is not None else PhysicsParams()
        self.space = pm.Space()
        self.space.collision_slop = COLLISION_SLOP
        self.space.iterations = SOLVER_ITERATIONS
        self.arena = arena if arena is not None else Arena()
        self.goal = goal
        self.debris = list(debris)
        self.robot = robot
        for entity in (self.arena, self.goal, *self.debris, self.robot):
            entity.add_to(self.space, self.physics)
        static = (self.arena, self.goal)
        self._moving = (*self.debris, self.robot)
        self._background = Layer.of(
            Geometry(tuple(p for e in static for p in e.parts())), [q for e in static for q in e.poses()]
        )
        self._foreground = Geometry(tuple(p for e in self._moving for p in e.parts()))

    def step(self, action: Sequence[float]) -> None:
        """Apply `action` to the robot and advance one env step (10 physics substeps)."""
        self.robot.set_action(action)
        robot, space = self.robot, self.space
        for _ in range(SUBSTEPS):
            robot.update()
            space.step(DT)

    def debris_in_goal(self) -> int:
        """Number of debris whose every shape's bounding box lies wholly inside the goal zone."""
        return sum(self.goal.contains(d.shapes) for d in self.debris)

    def place_debris(self, index: int, position: tuple[float, float], angle: float = 0.0) -> None:
        """Teleport debris `index` to a pose at rest (for tests and scripted set-ups)."""
        body = self.debris[index].body
        body.position = position
        body.angle = angle
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(body)

    def scene(self) -> Scene:
        """A frozen snapshot of what is visible now, for `envs.sweep.render.render_scene`."""
        poses = np.array([q for e in self._moving for q in e.poses()])
        poses.setflags(write=False)
        return Scene(self._background, Layer(self._foreground, poses), self.robot.pose, self.arena.size)
