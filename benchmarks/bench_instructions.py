"""Instructions per control step of the simulator's stepping loop, counted by callgrind.

    .venv/bin/python benchmarks/bench_instructions.py [--tree DIR ...] [--until S] [--fleet]

Wall-clock figures on a loaded machine wander; instruction counts do not. For each source tree
(default: this one; give `--tree` more than once to compare checkouts side by side, e.g. the
commit before a speed change in a `git worktree`), this runs under `valgrind --tool=callgrind`
a script that loads the scenario's plan (compiled beforehand, outside valgrind, by that tree)
and builds `Simulation(plan, world, seed=1)`, once with `run(until_s=S)` and once without, and
prints the difference divided by the steps: the instructions per control step of the loop
alone, importing and setting up subtracted (what is made on first use inside the loop stays
in: count more than a few seconds). The
scenario is Listing 6.3 with its row gap widened to 2.0 m in its hall (bench_sim.py's run 1);
`--fleet` takes bench_sim.py's 50 robots instead (slow under valgrind: use `--until 5`).
Ratios of the trees are printed last. Needs valgrind (Debian package `valgrind`).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PATHS = """
import sys
sys.path[:0] = [{tree!r}, {tree!r} + "/runtime", {tree!r} + "/benchmarks"]
import bench_sim
from choreo_runtime import canonical_bytes, load_plan
from choreolang.world import load_world, parse_world
world = parse_world(bench_sim.FLEET_HALL) if {fleet!r} else load_world(bench_sim.HALL_6_3)
"""

# bench_sim compiles and loads the plan; keep the compiler's plan document instead.
COMPILE = (
    PATHS
    + """
bench_sim.load_plan = lambda plan: plan
plan = (bench_sim.fleet_50 if {fleet!r} else bench_sim.listing_6_3_wide)()[0]
open({plan_file!r}, "wb").write(canonical_bytes(plan))
"""
)

INNER = (
    PATHS
    + """
from choreolang.sim import Simulation
sim = Simulation(load_plan({plan_file!r}), world, seed=1)
if {step!r}:
    sim.run(until_s={until!r})
print("STEPS", sim.step_index)
"""
)


def _python(script: str, tree: Path, *wrapper: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*wrapper, sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=tree,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )


def count(
    tree: Path, plan_file: Path, step: bool, until: float | None, fleet: bool
) -> tuple[int, int]:
    """(instructions, steps) of the inner script under callgrind."""
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "callgrind.out"
        script = INNER.format(
            tree=str(tree), step=step, until=until, fleet=fleet, plan_file=str(plan_file)
        )
        run = _python(script, tree, "valgrind", "--tool=callgrind", f"--callgrind-out-file={out}")
        if run.returncode != 0:
            raise SystemExit(f"{tree}: the script failed under valgrind:\n{run.stderr[-2000:]}")
        steps = int(re.search(r"STEPS (\d+)", run.stdout).group(1))  # type: ignore[union-attr]
        totals = re.search(r"^(?:summary|totals): (\d+)", out.read_text(), re.MULTILINE)
        if totals is None:
            raise SystemExit(f"{tree}: no instruction total in the callgrind output")
        return int(totals.group(1)), steps


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--tree", action="append", type=Path, help="source tree (repeatable)")
    parser.add_argument("--until", type=float, default=None, help="simulated seconds to run")
    parser.add_argument("--fleet", action="store_true", help="the 50-robot fleet")
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (Debian: apt-get install valgrind)")
    trees = [t.resolve() for t in (args.tree or [ROOT])]
    what = "50 robots" if args.fleet else "Listing 6.3 wide"
    span = "the whole run" if args.until is None else f"the first {args.until:g} s"
    print(f"{what}, {span}: instructions per control step (valgrind --tool=callgrind)")
    figures = []
    for tree in trees:
        with tempfile.TemporaryDirectory() as scratch:
            # The plan is compiled (by that tree's compiler) outside valgrind: only the
            # simulation is counted.
            plan_file = Path(scratch) / "plan.json"
            made = _python(
                COMPILE.format(tree=str(tree), fleet=args.fleet, plan_file=str(plan_file)), tree
            )
            if made.returncode != 0:
                raise SystemExit(f"{tree}: compiling the scenario failed:\n{made.stderr[-2000:]}")
            with_steps, steps = count(tree, plan_file, True, args.until, args.fleet)
            without, _ = count(tree, plan_file, False, args.until, args.fleet)
        per_step = (with_steps - without) / max(steps, 1)
        figures.append(per_step)
        print(f"  {tree!s:<40} {per_step / 1e6:>8.2f} M  ({steps} steps)")
    for tree, figure in zip(trees[1:], figures[1:], strict=True):
        print(f"  {trees[0].name} / {tree.name}: {figures[0] / figure:.2f}×")


if __name__ == "__main__":
    main()
