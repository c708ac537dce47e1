"""The tutorial scenario printed by `choreo demo` (the thesis's `check_scenario demo`)."""

from __future__ import annotations

from importlib import resources


def demo_text() -> str:
    """The commented demo scenario (choreolang/demo.choreo), which passes `choreo check`."""
    return resources.files("choreolang").joinpath("demo.choreo").read_text("utf-8")
