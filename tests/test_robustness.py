"""Whatever bytes arrive, `choreo check` answers with diagnostics and exit 0, 1 or 2 — never a
traceback and never an internal error (E001), in any output format."""

from __future__ import annotations

import contextlib
import io
import json
import random
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from choreolang import cli
from tests.conftest import EXAMPLES

EXAMPLE_TEXTS = [p.read_text("utf-8") for p in sorted(EXAMPLES.glob("*.choreo"))]
SETTINGS = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
)
ODD_NUMBERS = [
    "1e400", "-1e400", "1E3", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "-0", "+0",
    "-0.0", "0x10", "1_000", "1" * 400, "0." + "1" * 400, "1.2.3", "--1", "+-1", ".", "-.",
    "+", "1.", ".5", "١٢", "１２", "1,5", "2m", "9" * 9, "9" * 10, "1e-7", "\u22121",
]  # fmt: skip
WORDS = [
    "robots", "groups", "start", "row", "column", "triangle", "square", "grid", "move",
    "circle", "newVL", "wait", "spin", "say", "speed", "R1", "R2", "g1", "R1,R2", "R1;R2",
    "R1:husky", ",", ";", ":", '"hi"', '"', "#", "# c", "\t", "\r", "\x00", "🤖", "é",
]  # fmt: skip


def run_check(data: bytes, fmt: str) -> tuple[int, str, str]:
    """Run the real CLI entry point on a file holding `data`."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.choreo"
        path.write_bytes(data)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli.main(["check", "--format", fmt, str(path)])
    return code, out.getvalue(), err.getvalue()


def assert_graceful(data: bytes) -> list[dict[str, object]]:
    """Every format: exit 0/1/2, no traceback; JSON parses and holds no internal error."""
    code, out, err = run_check(data, "json")
    assert code in (0, 1), (code, err)
    diagnostics = json.loads(out)
    assert not [d for d in diagnostics if str(d["code"]).startswith("E")], diagnostics
    assert (code == 1) == any(d["severity"] == "error" for d in diagnostics)
    for fmt in ("human", "short", "github"):
        other, text, err = run_check(data, fmt)
        assert other == code and "Traceback" not in text + err
    return diagnostics


@SETTINGS
@given(st.text())
def test_random_text(text: str) -> None:
    assert_graceful(text.encode("utf-8", errors="surrogatepass"))


@SETTINGS
@given(st.binary(max_size=400))
def test_random_bytes(data: bytes) -> None:
    diagnostics = assert_graceful(data)
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as error:
        (d,) = diagnostics
        assert d["code"] == "P001" and f"byte offset {error.start}" in str(d["message"])


@SETTINGS
@given(st.lists(st.sampled_from(WORDS + ODD_NUMBERS), max_size=12), st.sampled_from(WORDS[:15]))
def test_token_soup(words: list[str], head: str) -> None:
    line = " ".join([head, *words])
    assert_graceful(f"robots R1 R2\nrow R1,R2 0 1.2\n{line}\nmove 1 0\n".encode())


@SETTINGS
@given(st.sampled_from(ODD_NUMBERS), st.sampled_from(ODD_NUMBERS), st.sampled_from(ODD_NUMBERS))
def test_odd_numbers_everywhere(a: str, b: str, c: str) -> None:
    text = (
        f"robots R1 R2\nrow R1,R2 {a} {b}\nmove {a} {b}\ncircle {a} {b} {c}\n"
        f"wait {c}\nspin {a}\nspeed {b}\nsquare R1,R2;R3,R4 {a},{b} {c};{a}\n"
    )
    assert_graceful(text.encode())


def test_very_long_lines() -> None:
    for line in [
        "move " + "1" * 100_000 + " 0",
        "robots " + " ".join(f"R{i}" for i in range(20_000)),
        "say " + '"' + "x" * 200_000,
        "#" * 300_000,
        "row " + ",".join(f"R{i}" for i in range(10_000)) + " 0 1",
    ]:
        assert_graceful(f"robots R1\n{line}\n".encode())


def _mutate(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    tokens = [line.split(" ") for line in lines]
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(tokens))
        op = rng.choice(["delete", "duplicate", "swap", "shuffle", "drop-line", "dup-line"])
        row = tokens[i]
        if op == "delete" and row:
            del row[rng.randrange(len(row))]
        elif op == "duplicate" and row:
            j = rng.randrange(len(row))
            row.insert(j, row[j])
        elif op == "swap" and len(row) > 1:
            j, k = rng.sample(range(len(row)), 2)
            row[j], row[k] = row[k], row[j]
        elif op == "shuffle":
            rng.shuffle(tokens)
        elif op == "drop-line":
            del tokens[i]
            if not tokens:
                break
        elif op == "dup-line":
            tokens.insert(i, list(row))
    return "\n".join(" ".join(row) for row in tokens) + "\n"


@SETTINGS
@given(st.integers(0, len(EXAMPLE_TEXTS) - 1), st.randoms(use_true_random=False))
def test_mutated_examples(index: int, rng: random.Random) -> None:
    assert_graceful(_mutate(EXAMPLE_TEXTS[index], rng).encode())


def test_special_inputs() -> None:
    for data in [
        b"",
        b"\n\n\n",
        b"\xef\xbb\xbf",
        b"\xef\xbb\xbfrobots R1\nrow R1 0 0\n",
        b"\x00\x00",
        b"robots R1\x00\n",
        b"\r\r\r",
        b"robots R1\r",
        "robots R1\u2028row R1 0 0\n".encode(),
        "robots R1\u00a0R2\n".encode(),
        b"\xff\xfe" + "robots R1\n".encode("utf-16-le"),
    ]:
        assert_graceful(data)
