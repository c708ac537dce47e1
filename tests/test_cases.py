"""Data-driven diagnostics tests: scenarios under tests/cases/ carry their expectations inline.

A trailing comment `# E: P101@7 P102` on a line expects those errors on that line (at column 7
where `@7` is given); `# W: ...` expects warnings. Every diagnostic the scenario produces must be
expected, and every expectation met.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from choreolang.pipeline import check_bytes

CASES = Path(__file__).resolve().parent / "cases"
_EXPECT = re.compile(r"#\s*([EW]):\s*((?:[A-Z]\d{3}(?:@\d+)?\s*)+)$")
_SEVERITY = {"E": "error", "W": "warning"}


def expectations(text: str) -> list[tuple[int, str, str, int | None]]:
    """(line, severity, code, column or None) for every inline expectation."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        m = _EXPECT.search(line)
        if not m:
            continue
        for item in m.group(2).split():
            code, _, column = item.partition("@")
            found.append((number, _SEVERITY[m.group(1)], code, int(column) if column else None))
    return found


@pytest.mark.parametrize(
    "path", sorted(CASES.rglob("*.choreo")), ids=lambda p: str(p.relative_to(CASES))
)
def test_case(path: Path) -> None:
    data = path.read_bytes()
    expected = expectations(data.decode("utf-8"))
    result = check_bytes(path.name, data)
    actual = []
    for d in result.diagnostics:
        position = result.source.position(d.span.start)
        actual.append((position.line, d.severity.value, d.code, position.column))
    # compare columns only where the expectation gives one
    columns = {(line, code): col for line, _, code, col in expected}
    shown = sorted(
        (line, sev, code, col if columns.get((line, code)) is not None else None)
        for line, sev, code, col in actual
    )
    report = "\n".join(
        f"{path.name}:{line}:{col}: {code} {d.message}"
        for (line, _, code, col), d in zip(actual, result.diagnostics, strict=True)
    )
    assert shown == sorted(expected), f"produced:\n{report}"
