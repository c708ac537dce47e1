"""The show's length is bounded before compiling (C248), and so is the cruise speed (C249).

Numbers of up to nine digits parse; a show they make years long used to take the compiler and
the verifier minutes and gigabytes (or an E001 MemoryError). The checker now rejects it from
the timeline alone, so the slow stages never run.
"""

from __future__ import annotations

import pytest

from choreolang import checker, timeline
from choreolang.models import RobotModel
from choreolang.parser import parse
from choreolang.pipeline import check_bytes
from choreolang.rules.duration import show_crossings
from choreolang.source import SourceFile
from tests.conftest import EXAMPLES

HEADER = "robots R1 R2\nrow R1,R2 0 1.2\n"


@pytest.mark.parametrize(
    "body",
    [
        "move 99999999 0\n",
        "spin 360000000\n",
        "wait 999999999\n",
        "wait 100000\n",
        "move 10000 0\n",
        "circle 3 360000000 0.2\n",
        "circle 3 90 0.000000001\n",  # ω so small that a quarter circle takes 50 years
        "move 2 0\nwait 3597\nmove 2 0\n",  # just over the hour in all, during the last line
    ],
)
def test_long_shows_are_rejected_before_compiling(body: str) -> None:
    result = check_bytes("long.choreo", (HEADER + body).encode())
    assert [d.code for d in result.diagnostics] == ["C248"]
    d = result.diagnostics[0]
    assert result.source.position(d.span.start).line == HEADER.count("\n") + body.count("\n")
    assert "more than an hour" in d.message and d.hint
    assert result.compiled is None and result.verification is None


def test_a_fast_fleet_model_still_may_not_drive_1000_km() -> None:
    fast = {"fast": RobotModel("fast", 0.5, 0.4, 1000.0, a_max_m_s2=1000.0)}
    text = "robots R1:fast R2:fast\nrow R1,R2 0 1.2\nmove 6000 0\nmove 4001 0\nmove 2 0\n"
    result = check_bytes("fast.choreo", text.encode(), fast)  # 15 s, but 10 km
    assert [d.code for d in result.diagnostics] == ["C248"]
    assert result.source.position(result.diagnostics[0].span.start).line == 4
    assert "10 km" in result.diagnostics[0].message and result.compiled is None


def test_tiny_speed_is_too_slow_not_a_reversal() -> None:
    result = check_bytes("slow.choreo", (HEADER + "speed 0.0000000000000001\nmove 2 0\n").encode())
    assert [d.code for d in result.diagnostics] == ["C249"]
    assert "0.01 m/s" in result.diagnostics[0].message


def test_slowest_speed_allowed() -> None:
    result = check_bytes("slow.choreo", (HEADER + "speed 0.01\nmove 2 0\n").encode())
    assert not result.has_errors, result.diagnostics


def test_parallel_subformations_do_not_add_up() -> None:
    text = (
        "robots R1 R2\ngroups\nleft R1\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n"
        "row R1 0 0\nrow R2 0 0\nnewVL\nwait 2000 left\nwait 2000 right\n"
    )
    context = _context(text)
    crossings, length = show_crossings(context)
    assert crossings == [] and 2000 < length.duration_s < 2010 and length.path_m == 2
    crossings, _ = show_crossings(context, limit_s=1000)  # each subformation passes it
    assert sorted(c.unit.group or "" for c in crossings) == ["left", "right"]


def _context(text: str) -> checker.Context:
    source = SourceFile("s.choreo", text)
    program = parse(source).program
    assert program is not None
    show, structure = timeline.build(program)
    return checker.make_context(source, program, show, structure)


def test_bound_is_a_lower_bound_on_the_compiled_length() -> None:
    compared = []
    for path in sorted(EXAMPLES.glob("*.choreo")):
        result = check_bytes(path.name, path.read_bytes())
        if result.compiled is None or result.compiled.plan is None:
            continue  # the examples of mistakes
        bound = show_crossings(_context(path.read_text("utf-8")))[1].duration_s
        duration = result.compiled.plan["duration"]
        assert 0 < bound <= duration + 1e-6, path.name
        compared.append((path.name, round(bound / duration, 2)))
    assert len(compared) >= 5, compared
