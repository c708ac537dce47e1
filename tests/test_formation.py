"""Slot offsets from formation lines: rows centred, leader 0.5 m ahead of the front row."""

from __future__ import annotations

import pytest

from choreolang.ast import Formation
from choreolang.formation import Offset, slot_offsets
from choreolang.parser import parse
from choreolang.source import SourceFile


def formation(line: str) -> Formation:
    program = parse(SourceFile("t", f"robots A B C D E\n{line}\n")).program
    assert program is not None
    body = program.body[0]
    assert isinstance(body, Formation)
    return body


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("row A,B 0 1.2", {"A": (0.5, 0.6), "B": (0.5, -0.6)}),
        ("row A 0 0", {"A": (0.5, 0.0)}),
        ("column A;B;C 1.5 0", {"A": (0.5, 0), "B": (2.0, 0), "C": (3.5, 0)}),
        ("column A;B;C 1.5,2 0", {"A": (0.5, 0), "B": (2.0, 0), "C": (4.0, 0)}),
        (
            "square A,B;C,D 1.2 1;1",
            {"A": (0.5, 0.5), "B": (0.5, -0.5), "C": (1.7, 0.5), "D": (1.7, -0.5)},
        ),
        ("triangle A;B,C 2.0 1.6", {"A": (0.5, 0), "B": (2.5, 0.8), "C": (2.5, -0.8)}),
        # uneven spacing: the row is centred on the midpoint of its outermost robots
        ("row A,B,C 0 1,2", {"A": (0.5, 1.5), "B": (0.5, 0.5), "C": (0.5, -1.5)}),
        ("grid A,B;C,D,E 2 1;1,3", {"A": (0.5, 0.5), "B": (0.5, -0.5), "C": (2.5, 2.0),
                                   "D": (2.5, 1.0), "E": (2.5, -2.0)}),
    ],
)  # fmt: skip
def test_offsets(line: str, expected: dict[str, tuple[float, float]]) -> None:
    offsets = slot_offsets(formation(line))
    assert offsets is not None
    assert offsets == {k: Offset(float(b), float(d)) for k, (b, d) in expected.items()}


@pytest.mark.parametrize(
    "line",
    ["square A,B;C,D 1.2,1 1;1", "row A,B,C 0 1,2,3", "square A,B;C,D 1.2 1;1;1", "row A,B 0 1;1"],
)
def test_counts_that_do_not_fit_give_none(line: str) -> None:
    assert slot_offsets(formation(line)) is None
