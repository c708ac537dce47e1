"""One plan shared by every simulated robot, with its slot evaluations remembered.

Every robot evaluates its teammates' slots at each scan's stamp (to mask their planned
footprints out of its cloud), and at that plan time each teammate has evaluated its own slot
already, in its control step. On real robots those evaluations happen on different computers;
in the simulator they happen in one process on one `Plan`, so they are remembered: the same
role at the same plan time gives the same floats, so the robots' results are exactly those of
evaluating afresh. Only the plan's public, pure function `slot_pose` is remembered; everything
else goes to the plan itself.
"""

from __future__ import annotations

from typing import Any

from choreo_runtime.plan import Plan

REMEMBERED = 4096
"""Evaluations kept; beyond this the memory starts again (plan time only moves forward)."""


class SharedPlan:
    """`plan` with `slot_pose` remembered by (role, plan time)."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        # What the runtimes read often, as plain attributes (the plan never changes).
        self.roles = plan.roles
        self.robots = plan.robots
        self.duration = plan.duration
        self.digest = plan.digest
        self.events = plan.events
        # Twists are asked for half a period ahead, never twice: nothing to remember.
        self.slot_twist = plan.slot_twist
        self._poses: dict[tuple[str, float], tuple[float, float, float]] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self.plan, name)

    def slot_pose(self, role: str, t: float) -> tuple[float, float, float]:
        """`Plan.slot_pose`, remembered."""
        pose: tuple[float, float, float] | None
        if type(t) is not float:  # True == 1.0: only floats are remembered
            pose = self.plan.slot_pose(role, t)
            return pose
        key = (role, t)
        pose = self._poses.get(key)
        if pose is None:
            pose = self.plan.slot_pose(role, t)
            if len(self._poses) >= REMEMBERED:
                self._poses.clear()
            self._poses[key] = pose
        return pose
