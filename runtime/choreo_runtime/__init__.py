"""choreo_runtime: the code every robot runs (Python 3.8-compatible, numpy only).

The names below are imported from their modules on first use (PEP 562), so that a tool that
only loads plans (`choreo check`, the verifier) does not import the controllers, the safety
monitor and the start synchronisation as well.
"""

import importlib
from typing import Any, List

_EXPORTS = {
    "CONTROLLERS": "control",
    "ThesisConfig": "control",
    "TrackingGains": "control",
    "VelocityCommand": "control",
    "RuntimeInputError": "geometry",
    "PLAN_FORMAT": "plan",
    "PLAN_VERSION": "plan",
    "SUPPORTED_VERSIONS": "plan",
    "Event": "plan",
    "Plan": "plan",
    "PlanError": "plan",
    "RobotSpec": "plan",
    "Segment": "plan",
    "Turn": "plan",
    "canonical_bytes": "plan",
    "load_plan": "plan",
    "plan_digest": "plan",
    "seal_and_load": "plan",
    "seal_plan": "plan",
    "turn_duration_s": "plan",
    "Mode": "robot",
    "OperatorCommand": "robot",
    "RobotRuntime": "robot",
    "RobotState": "robot",
    "RuntimeConfig": "robot",
    "StepOutput": "robot",
    "StepRecord": "robot",
    "STOP_SENTENCE": "safety",
    "ObstacleReport": "safety",
    "RuntimeEvent": "safety",
    "SafetyConfig": "safety",
    "SafetyState": "safety",
    "Echo": "sync",
    "StartSync": "sync",
    "SyncConfig": "sync",
    "SyncMessage": "sync",
    "SyncPhase": "sync",
}
"""Each public name and the module of the package that defines it."""

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError("module {!r} has no attribute {!r}".format(__name__, name))
    value = getattr(importlib.import_module("." + module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> List[str]:
    return sorted(set(globals()) | set(_EXPORTS))
