"""The verifier's options on `choreo check`: `--world W`, `--margin M`, `--report DIR`.

    choreo check show.choreo --world thesis-room --margin 0.15 --report out/

`--world` takes a world file (docs/world-format.md) or a named world (`thesis-room`); a world
that cannot be read is a usage error (exit 2) before any scenario is checked. `--report`
writes the verifier's plots and JSON (choreolang.verify.report) into DIR, or into DIR/<name>/
per scenario when several are checked.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from choreolang.pipeline import CheckResult


def _margin(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a distance in metres: {text!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"the margin must be ≥ 0 m, got {text}")
    return value


def add_check_options(parser: argparse.ArgumentParser) -> None:
    """Add `--world`, `--margin` and `--report` to the `check` parser."""
    from choreolang.named_worlds import NAMED_WORLDS
    from choreolang.verify import DEFAULT_MARGIN_M

    names = ", ".join(sorted(NAMED_WORLDS))
    parser.add_argument(
        "--world",
        metavar="W",
        help=f"a world file (.toml) or a named world ({names}): the room and obstacles the "
        "robots must keep clear of, and where the formation starts in it",
    )
    parser.add_argument(
        "--margin",
        type=_margin,
        default=DEFAULT_MARGIN_M,
        metavar="M",
        help=f"free distance required between footprints, walls and obstacles, in metres "
        f"(default {DEFAULT_MARGIN_M:.2f})",
    )
    parser.add_argument(
        "--report",
        metavar="DIR",
        help="write the verifier's plots (PNG) and data (JSON) into DIR",
    )


def check_options(args: argparse.Namespace) -> dict[str, Any] | None:
    """The verifier's keyword arguments for `pipeline.check_bytes`; None (after saying why on
    standard error) when the world cannot be read."""
    from choreolang.verify import DEFAULT_MARGIN_M

    world = None
    if getattr(args, "world", None):
        from choreolang.world import WorldError, load_world

        try:
            world = load_world(args.world)
        except WorldError as error:
            print(f"choreo: error: {error}", file=sys.stderr)
            return None
    return {"world": world, "margin_m": getattr(args, "margin", DEFAULT_MARGIN_M)}


def write_reports(args: argparse.Namespace, results: Sequence[CheckResult]) -> bool:
    """Write `--report` for every checked scenario that got as far as the verifier.

    Returns False (after saying why on standard error) when a report could not be written.
    """
    directory = getattr(args, "report", None)
    if not directory:
        return True
    from choreolang.verify.report import write_report

    ok = True
    several = len(results) > 1
    for result in results:
        name = result.source.name
        if result.verification is None:
            print(
                f"choreo: note: no report for {name}: it did not compile (fix its errors first)",
                file=sys.stderr,
            )
            continue
        target = Path(directory)
        if several:
            target = target / (Path(name).stem or "stdin")
        try:
            write_report(result.verification, target)
        except OSError as error:
            print(f"choreo: error: cannot write the report into {target}: {error}", file=sys.stderr)
            ok = False
    return ok
