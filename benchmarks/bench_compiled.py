"""How much faster the simulator gets with the robots' runtime compiled: the same source.

    .venv/bin/python benchmarks/bench_compiled.py [--pairs N] [--until S]

The robots run `choreo_runtime` as plain Python (3.8, numpy only), and the simulator runs that
very code. This benchmark asks how much of the gap to the 200× target on Listing 6.3 wide
(bench_sim.py, run 1) a compiler could close without touching the code: it copies
runtime/choreo_runtime to a temporary directory, compiles every module but `__init__` with
Cython (pure-Python mode: no annotation or line of it changed), and runs the simulation of
Listing 6.3 wide in fresh interpreters, alternating the plain and the compiled runtime (N
pairs). Printed: the best speed of each, the median ratio of their stepping loops' wall times
over the pairs, whether the two give the same trace bit for bit, and, from one instrumented
run of each (bench_sim's breakdown), the time per step in the runtimes and the ceilings
`bench_sim.print_ceilings` prints: one process whose simulator costs nothing, every core of the
machine busy with nothing lost between processes, and only the runtimes and the ray casting
shared by the cores.

Needs Cython (`.venv/bin/pip install cython`), a C compiler and the Python headers (Debian:
gcc, python3-dev); without Cython it says so and exits 2. Cython is not a
dependency of choreo: the compiled copy exists only for this measurement.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNTIME = ROOT / "runtime" / "choreo_runtime"


def child(runtime_dir: str, until_s: float | None, instrumented: bool) -> None:
    """One run in this fresh interpreter, with `choreo_runtime` from `runtime_dir` (imported
    before anything else can import the plain one); one JSON line on stdout."""
    sys.path.insert(0, runtime_dir)
    for name in ("geometry", "plan", "plan_eval", "control", "safety", "sync", "robot"):
        __import__(f"choreo_runtime.{name}")
    robot_file = sys.modules["choreo_runtime.robot"].__file__ or ""
    if not robot_file.startswith(runtime_dir):
        raise SystemExit(f"choreo_runtime.robot came from {robot_file}, not {runtime_dir}")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_sim

    plan, _ = bench_sim.listing_6_3_wide()
    world = bench_sim.load_world(bench_sim.HALL_6_3)
    out: dict = {"robot_module": Path(robot_file).name}
    if instrumented:
        out["parts"] = bench_sim.breakdown(plan, world, until_s)
    else:
        sim = bench_sim.Simulation(plan, world, seed=1)
        sim.run(until_s=until_s)
        digest = hashlib.sha256()
        for poses in sim.trace.poses:
            digest.update(poses.tobytes())
        out.update(
            speed=sim.t_s / sim.wall_time_s,
            wall_s=sim.wall_time_s,
            steps=sim.step_index,
            trace=digest.hexdigest(),
        )
    print(json.dumps(out))


def compile_copy(into: Path) -> Path:
    """A copy of choreo_runtime in `into`, every module but `__init__` compiled in place."""
    package = into / "choreo_runtime"
    shutil.copytree(RUNTIME, package, ignore=shutil.ignore_patterns("__pycache__"))
    modules = sorted(str(p) for p in package.glob("*.py") if p.name != "__init__.py")
    done = subprocess.run(
        [sys.executable, "-m", "Cython.Build.Cythonize", "-i", "-3", "-q", "-j", "2", *modules],
        cwd=into,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"compiling with Cython failed:\n{done.stdout}{done.stderr}")
    built = sorted(package.glob("*.so"))
    if len(built) != len(modules):
        raise SystemExit(f"Cython built {len(built)} of {len(modules)} modules")
    return into


def run(runtime_dir: Path, until_s: float | None, instrumented: bool = False) -> dict:
    command = [sys.executable, __file__, "--child", str(runtime_dir)]
    if until_s is not None:
        command += ["--until", str(until_s)]
    if instrumented:
        command.append("--instrumented")
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"a run failed ({' '.join(command)}):\n{done.stderr}")
    result: dict = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def row(label: str, figure: str, note: str = "") -> None:
    print(f"  {label:<56} {figure:>10}  {note}".rstrip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=3, help="plain/compiled pairs (default 3)")
    parser.add_argument("--until", type=float, default=None, metavar="S")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--instrumented", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.until, args.instrumented)
        return
    if args.pairs < 1:
        parser.error("--pairs must be at least 1")
    try:
        import Cython
    except ImportError:
        print("bench_compiled: needs Cython (.venv/bin/pip install cython)", file=sys.stderr)
        raise SystemExit(2) from None
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _machine import machine
    from bench_sim import print_ceilings

    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="choreo-compiled-") as tmp:
        compiled = compile_copy(Path(tmp))
        plain = ROOT / "runtime"
        trees = {"plain Python": plain, f"compiled (Cython {Cython.__version__})": compiled}
        results: dict[str, list[dict]] = {name: [] for name in trees}
        for _ in range(args.pairs):
            for name, tree in trees.items():
                results[name].append(run(tree, args.until))
        instrumented = {name: run(tree, args.until, True) for name, tree in trees.items()}
    part = "" if args.until is None else f", the first {args.until:g} s"
    print(f"Listing 6.3, row gap 2.0 m, 4 robots, 256 rays, 10 Hz{part}:")
    for name, runs in results.items():
        row(
            f"{name}: simulated / wall time of the stepping loop",
            f"{max(r['speed'] for r in runs):.1f}×",
            f"(best of {len(runs)}; {runs[0]['robot_module']})",
        )
    names = list(trees)
    ratios = [p["wall_s"] / c["wall_s"] for p, c in zip(*results.values(), strict=True)]
    row(
        "wall time plain / compiled (loop)",
        f"{statistics.median(ratios):.2f}",
        f"(median; {min(ratios):.2f}–{max(ratios):.2f} over {len(ratios)} side-by-side pairs)",
    )
    traces = {r["trace"] for runs in results.values() for r in runs}
    row("the same trace, bit for bit", "yes" if len(traces) == 1 else "NO", f"({len(traces)})")
    for name in names:
        parts = dict(instrumented[name]["parts"])
        whole, runtime = parts.pop("whole step"), parts.pop("runtime")
        print(f"{name}, instrumented: one step {whole:.0f} µs, {runtime:.0f} µs in the runtimes")
        print_ceilings(whole, runtime, parts)
    if len(traces) != 1:
        raise SystemExit("the compiled runtime gave another trace")


if __name__ == "__main__":
    main()
