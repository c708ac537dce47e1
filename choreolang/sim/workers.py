"""The robots' runtimes in worker processes: `Simulation.run` with `SimConfig.workers` > 1.

Within one control step the robots are independent: each gets its pose, the clouds and the
network messages that have arrived (a message broadcast in step k arrives in step k + 1 at the
earliest), and then steps. Everything that couples them — the network's random draws and
deliveries, the kinematics and its noise, the ray casting, the contacts — stays in the main
process, in the order of the in-process loop. So a step with workers is:

1. the main process works out what every robot gets (poses, the clouds and messages due) and
   sends each worker ONE message with its robots' share (a message addressed to several of a
   worker's robots goes once, with their indices);
2. meanwhile it steps its own robots (and casts this step's rays when their clouds arrive
   only later, `latency_s` > 0);
3. it receives each worker's ONE reply — its robots' `StepOutput`s, modes and agreed start
   instants (and, once every start is known, their last slots for `_settled`) — and goes on
   as the in-process loop does: broadcasts in robot order, kinematics, contacts.

The runtimes are the robots' own `RobotRuntime`s, moved to the workers by pickling (the plan
goes as its bytes, and each worker keeps its own `SharedPlan`: a pure cache). The same calls
with the same floats in the same order per robot give the same results, bit for bit. While a
worker starts (a fresh interpreter: ~0.3–0.5 s), the main process steps every robot; then it
hands the worker its robots' runtimes as they are at that step (`HAND_OVER_AT_STEP`). While
the run lasts, `Simulation.runtimes` holds a `RemoteRuntime` (mode, start instant, last slot)
for each robot in a worker; when it ends, the workers pickle their runtimes back and
`Simulation.runtimes` holds the real, final objects again.

A worker is `python -c` on one end of a socket pair (`_Worker`), not a fork: forking the main
process would copy whatever threads it runs (the CLI's progress bar, a live view) in the
middle of what they hold, and multiprocessing's spawn and forkserver would import the
caller's main script again in the worker. It runs in a session of its own and ignores SIGINT
(Ctrl-C interrupts the main process, which ends the workers), and ends when its socket closes,
so it does not outlive the main process. A worker that raises — stepping, answering a slot
query, pickling its runtimes back — hands its exception back (raised again in the main
process: while stepping, the one the in-process loop would have met first); one that cannot
be started, dies or does not answer within `REPLY_TIMEOUT_S` is a `SimulationError`. POSIX
only (`pass_fds`).
"""

from __future__ import annotations

import gc
import io
import math
import multiprocessing
import multiprocessing.connection
import os
import pickle
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from choreo_runtime.layered import LayeredScan
from choreo_runtime.plan import Plan, load_plan
from choreo_runtime.robot import RobotRuntime, StepOutput
from choreo_runtime.sync import SyncMessage

from choreolang.sim.shared_plan import SharedPlan

HAND_OVER_AT_STEP: int | None = None
"""None: the workers get their runtimes as soon as they have started, this process stepping
every robot until then (a worker takes ~0.3–0.5 s to start); a step index: wait for them and
hand over at that step (the tests: deterministic)."""
REPLY_TIMEOUT_S = 300.0
"""Give up on a worker that has not answered one request for this long (a step of a
thousand robots takes well under a second)."""
START_TIMEOUT_S = 120.0
"""... or that has not started (and loaded its runtimes) this long after it was asked to."""
PROTOCOL = pickle.HIGHEST_PROTOCOL

POSE, CLOUD, MESSAGE, STEP = range(4)
"""The phases of a robot's step, in the in-process loop's order: what fails first there
is the exception raised (`Failure.key`)."""

_STEP, _FINISH = "step", "finish"

Route = tuple[list[int], list[list[int]]]
"""`WorkerPool.route`."""


MAIN_WORK_ROBOTS = (1.0, 0.02)
"""The main process's own share of a step before it waits for the workers — ray casting, the
network, sending the workers their parts — as robots' runtimes: a + b × robots of them.
Measured (thread CPU time per step, Listing 6.3 wide and the 50-robot benchmark): with 4
robots the main process's part without robots is ~1.1 robots' worth (a worker's IPC included),
with 50 robots ~2; kinematics, contacts and receiving come after the wait, whoever steps."""


def worker_groups(robots: int, workers: int) -> list[list[int]]:
    """Which robots each worker process steps when `workers` processes share `robots`
    (the main process keeps the others, the first ones); [] when one process does all.

    The main process also does the simulator's own work (`MAIN_WORK_ROBOTS`), so it keeps
    fewer robots than a worker: as many that it is as busy as each worker."""
    processes = min(workers, robots)
    if processes <= 1:
        return []
    a, b = MAIN_WORK_ROBOTS
    share = robots / processes - (processes - 1) / processes * (a + b * robots)
    keep = max(0, min(robots - (processes - 1), round(share)))
    rest = robots - keep
    groups = []
    first = keep
    for w in range(processes - 1):
        n = rest // (processes - 1) + (1 if w < rest % (processes - 1) else 0)
        groups.append(list(range(first, first + n)))
        first += n
    return groups


POSIX = os.name == "posix" and hasattr(select, "poll")
"""Whether worker processes can run here (`pass_fds`, `select.poll`): not on Windows."""

AUTO_MIN_ROBOT_STEPS = 20_000
"""`SimConfig.workers = "auto"` uses workers for a run of at least this many robot-steps
(robots × expected control steps): about 5 s of the robots' runtimes. Measured in thread CPU
time per step (the critical path: the main process's part, the worker's, the exchange), 4
robots gain nothing — the exchange and the runtimes running slower in both processes (see
docs/benchmarks.md, "Session 4") eat what the second core gives (Listing 6.3 wide: ~1,080 µs
against ~1,080 in one process) — while 50 robots do (~9.7 ms against ~14 ms); and a short
run is over before a worker has started (~0.3–0.5 s)."""


def cores() -> int:
    """The processors this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def idle_cores() -> float:
    """The processors that nothing else keeps busy: `cores` less the last minute's load
    average (where there is one)."""
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = 0.0
    return cores() - load


def auto_workers(robots: int, steps: float) -> int:
    """The processes `"auto"` uses for `robots` over about `steps` control steps: when the
    run is long enough (`AUTO_MIN_ROBOT_STEPS`), this one and one more per core that is idle
    (with half a core to spare: a worker on a busy core waits for it every step, and the run
    gets slower, not faster), at most one per robot; else 1 (and always 1 where workers
    cannot run, `POSIX`)."""
    if not POSIX or robots * steps < AUTO_MIN_ROBOT_STEPS:
        return 1
    # This process counts in the load once it runs: half a core of it, on average.
    extra = math.floor(idle_cores() - 0.5)
    return max(1, min(cores(), robots, 1 + extra))


class WorkerError(Exception):
    """A worker's exception that could not be pickled back: its type name and text."""


class Failure:
    """An exception raised while stepping robots, with where the in-process loop would have
    met it: (phase, position in that phase's sequence)."""

    def __init__(self, key: tuple[int, int], error: BaseException) -> None:
        self.key = key
        self.error = error


# --- the plan travels as a reference -------------------------------------------------------


_RECEIVING: list[dict[str, Any]] = []
"""The plans (name → object) that the runtimes being unpickled refer to (`load_runtimes`)."""
_RECEIVING_LOCK = threading.Lock()


def _plan_named(name: str) -> Any:
    """The receiver's plan object called `name` (what a pickled plan reference unpickles to)."""
    return _RECEIVING[-1][name]


def dump_runtimes(runtimes: Sequence[RobotRuntime], plans: dict[str, Any]) -> bytes:
    """`runtimes` pickled, with the objects in `plans` (name → object: the plan and the shared
    plan, which do not pickle) left as references to the receiver's (`load_runtimes`)."""
    names = {id(obj): name for name, obj in plans.items()}

    def reference(obj: Any) -> tuple[Any, tuple[str]]:
        name = names.get(id(obj))
        if name is None:
            raise pickle.PicklingError(f"a runtime refers to another {type(obj).__name__}")
        return _plan_named, (name,)

    buffer = io.BytesIO()
    pickler = pickle.Pickler(buffer, PROTOCOL)
    # A table by type, looked up by the C pickler: a persistent_id would be a Python call for
    # every object pickled (a fleet's runtimes: 5 times slower).
    pickler.dispatch_table = {type(obj): reference for obj in plans.values()}
    pickler.dump(list(runtimes))
    return buffer.getvalue()


def load_runtimes(data: bytes, plans: dict[str, Any]) -> list[RobotRuntime]:
    """The runtimes of `dump_runtimes`, their plan references resolved by `plans`."""
    with _RECEIVING_LOCK:
        _RECEIVING.append(plans)
        try:
            runtimes: list[RobotRuntime] = loads(data)
        finally:
            _RECEIVING.pop()
    return runtimes


# --- the worker process --------------------------------------------------------------------


def serve(fd: int) -> None:
    """A worker on the socket `fd`: load the runtimes it is sent, then answer requests until
    told to finish (or the socket closes: the main process ended)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = multiprocessing.connection.Connection(fd)
    if not _send(conn, ("booted",)):
        return
    try:
        plan_bytes = conn.recv_bytes()
        try:
            plan = load_plan(plan_bytes)
        except Exception as error:  # handed back to the main process
            _send(conn, ("error", _portable(error)))
            return
        plans = {"plan": plan, "shared": SharedPlan(plan)}
        _send(conn, ("plan",))
        runtimes_bytes, offsets, indices = loads(conn.recv_bytes())
    except (EOFError, OSError):
        return
    try:
        runtimes = load_runtimes(runtimes_bytes, plans)
    except Exception as error:  # handed back to the main process
        _send(conn, ("error", _portable(error)))
        return
    _send(conn, ("ready",))
    while True:
        try:
            request = loads(conn.recv_bytes())
        except (EOFError, OSError):
            return
        kind = request[0]
        if kind == _STEP:
            reply: Any = _step(runtimes, offsets, indices, request)
        elif kind == _FINISH:
            try:
                data = dump_runtimes(runtimes, plans)
            except Exception as error:  # raised again in the main process
                data = pickle.dumps(("error", _portable(error)), PROTOCOL)
            _send_bytes(conn, data)
            return
        else:  # a slot query: (kind, plan time)
            try:
                reply = ("slots", [rt.slot_world(request[1]) for rt in runtimes])
            except Exception as error:  # raised again in the main process
                reply = ("error", _portable(error))
        if not _send(conn, reply):
            return


def _step(
    runtimes: list[RobotRuntime], offsets: list[float], indices: list[int], request: Any
) -> Any:
    """One control step of the worker's robots: (outputs, modes, start instants, last slots)
    or ("error", failure)."""
    _, t, poses, clouds, messages, final_s = request
    outputs, failure = step_robots(
        t, runtimes, offsets, indices, poses, unpack_clouds(clouds), messages
    )
    if failure is None:
        try:
            modes = [rt.mode for rt in runtimes]
            starts = [rt.sync.start_s for rt in runtimes]
            slots = None if final_s is None else [rt.slot_world(final_s) for rt in runtimes]
        except Exception as error:  # raised again in the main process
            failure = Failure((STEP + 1, 0), error)
    if failure is not None:
        return ("error", Failure(failure.key, _portable(failure.error)))
    return ("ok", outputs, modes, starts, slots)


def step_robots(
    t: float,
    runtimes: Sequence[RobotRuntime],
    offsets: Sequence[float],
    indices: Sequence[int],
    poses: Sequence[Sequence[float]],
    clouds: Iterable[tuple[int, int, float, float, Any]],
    messages: Iterable[tuple[int, float, Any, Sequence[int]]],
) -> tuple[list[StepOutput], Failure | None]:
    """One process's share of a control step (a worker's, or the main process's own robots):
    `runtimes` with their clock `offsets` and robot `indices`; their `poses` at true time t;
    the `clouds` (sequence, local robot, arrival, stamp — robot clocks —, scan) and `messages`
    (sequence, true arrival, payload, local recipients) due, in order. The calls are those of
    the in-process loop, robot by robot. The outputs, and the first failure (then the outputs
    are incomplete)."""
    outputs: list[StepOutput] = []
    key = (POSE, 0)
    try:
        for k, (rt, (x, y, th)) in enumerate(zip(runtimes, poses, strict=True)):
            key = (POSE, indices[k])
            rt.on_pose(t + offsets[k], x, y, th)
        for seq, k, arrival, stamp, cloud in clouds:
            key = (CLOUD, seq)
            runtimes[k].on_cloud(arrival, stamp, cloud)
        for seq, arrival, msg, local in messages:
            key = (MESSAGE, seq)
            if isinstance(msg, SyncMessage):
                for k in local:
                    runtimes[k].on_sync_message(arrival + offsets[k], msg)
            else:
                for k in local:
                    runtimes[k].on_teammate_state(msg)
        for k, rt in enumerate(runtimes):
            key = (STEP, indices[k])
            outputs.append(rt.step(t + offsets[k]))
    except Exception as error:
        return outputs, Failure(key, error)
    return outputs, None


def pack_clouds(clouds: list[tuple[int, int, float, float, Any]]) -> Any:
    """`clouds` (sequence, robot, arrival, stamp, scan) as they travel to a worker: when all
    are `LayeredScan`s of the same layers (the scans of one cast), their points in one array,
    as bytes — numpy pickles even a tiny array in ~7 µs, bytes take nothing. See
    `unpack_clouds`."""
    if not clouds:
        return clouds
    first = clouds[0][4]
    if not all(
        type(c[4]) is LayeredScan
        and c[4].layer_z is first.layer_z
        and c[4].layer_class is first.layer_class
        and c[4].points_xy.shape == first.points_xy.shape
        for c in clouds
    ):
        return clouds
    points = np.empty((len(clouds), *first.points_xy.shape), first.points_xy.dtype)
    for r, c in enumerate(clouds):
        points[r] = c[4].points_xy
    arrays = [
        (a.tobytes(), a.dtype.str, a.shape) for a in (points, first.layer_z, first.layer_class)
    ]
    return ([c[:4] for c in clouds], arrays)


def unpack_clouds(packed: Any) -> list[tuple[int, int, float, float, Any]]:
    """The clouds of `pack_clouds`, each scan a `LayeredScan` equal to the one packed."""
    if isinstance(packed, list):
        return packed
    heads, arrays = packed
    points, layer_z, layer_class = (
        np.frombuffer(data, dtype).reshape(shape).copy() for data, dtype, shape in arrays
    )
    scans = LayeredScan.fleet(points, layer_z, layer_class)
    return [(*head, scan) for head, scan in zip(heads, scans, strict=True)]


def loads(data: bytes) -> Any:
    """`pickle.loads` without the cyclic garbage collector: a fleet's sync messages are
    thousands of small objects, and collections started while they are made took longer
    than making them."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        return pickle.loads(data)
    finally:
        if enabled:
            gc.enable()


def _portable(error: BaseException) -> BaseException:
    """`error` if it survives pickling, else a WorkerError with its type, text and traceback."""
    try:
        pickle.loads(pickle.dumps(error, PROTOCOL))
    except Exception:  # any failure to pickle
        text = "".join(traceback.format_exception(type(error), error, error.__traceback__))
        return WorkerError(f"{type(error).__name__}: {error}\n{text}")
    return error


def _send(conn: multiprocessing.connection.Connection, reply: Any) -> bool:
    return _send_bytes(conn, pickle.dumps(reply, PROTOCOL))


def _send_bytes(conn: multiprocessing.connection.Connection, data: bytes) -> bool:
    try:
        conn.send_bytes(data)
    except (BrokenPipeError, OSError):
        return False
    return True


# --- the main process's side ---------------------------------------------------------------


class _Sync:
    __slots__ = ("start_s",)

    def __init__(self, start_s: float | None) -> None:
        self.start_s = start_s


class RemoteRuntime:
    """What the simulation reads of a runtime that steps in a worker: its role, mode, agreed
    start (`sync.start_s`) and last slot, as of the latest step. Anything else is asked of the
    real runtime, which `Simulation.runtimes` holds again once the run has ended."""

    def __init__(self, runtime: RobotRuntime, pool: WorkerPool, worker: int, local: int) -> None:
        self.role = runtime.role
        self.mode = runtime.mode
        self.sync = _Sync(runtime.sync.start_s)
        self._pool = pool
        self._where = (worker, local)
        self._final: tuple[float | None, Any] | None = None

    def slot_world(self, plan_time_s: float, role: str | None = None) -> Any:
        """`RobotRuntime.slot_world` of the runtime in the worker."""
        if role is None and self._final is not None and self._final[0] == plan_time_s:
            return self._final[1]
        if role is not None and role != self.role:
            raise AttributeError("only a remote runtime's own slot can be asked for")
        return self._pool.slot(self._where, plan_time_s)

    def __getattr__(self, name: str) -> Any:
        raise AttributeError(
            f"the runtime of {self.role} runs in a worker process until the run ends; "
            f"its {name!r} is not available before"
        )


class _Worker:
    """One worker process: `python -c` serving on one end of a socket pair."""

    def __init__(self, name: str, group: Sequence[int]) -> None:
        self.name = name
        self.stage = 0
        """0: starting; 1: booted, loading the plan; 2: ready for its runtimes."""
        self.indices = list(group)
        self.local = {i: k for k, i in enumerate(group)}
        mine, theirs = socket.socketpair()
        with mine, theirs:
            # The caller's import path (a script may have added to it): the pickled
            # runtimes' classes must be found there too.
            code = (
                f"import sys; sys.path[:0] = {sys.path!r}; "
                f"from choreolang.sim.workers import serve; serve({theirs.fileno()})"
            )
            # A session of its own: Ctrl-C in a terminal goes to the main process only,
            # which then ends the worker.
            self.process = subprocess.Popen(
                [sys.executable, "-c", code],
                pass_fds=[theirs.fileno()],
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
            self.conn = multiprocessing.connection.Connection(mine.detach())
        self.poller = select.poll()
        self.poller.register(self.conn.fileno(), select.POLLIN)

    @property
    def alive(self) -> bool:
        return self.process.poll() is None


class WorkerPool:
    """The worker processes of one run and which robots each steps (see the module
    docstring). `own` are the robots the main process keeps."""

    def __init__(
        self, plan: Plan, shared: Any, roles: Sequence[str], groups: Sequence[Sequence[int]]
    ) -> None:
        """Start one worker for each of `groups` (robot indices; the rest stay here). They
        boot (`boot`) while this process goes on, then get their runtimes (`hand_over`)."""
        self._plans: dict[str, Any] = {"plan": plan, "shared": shared}
        self._plan_bytes = plan.to_bytes()
        self._roles = list(roles)
        self._runtimes: list[RobotRuntime] = []
        self.workers: list[_Worker] = []
        self.remote: list[RemoteRuntime | None] = [None] * len(roles)
        self.owner = [-1] * len(roles)
        """Robot index → worker index (−1: the main process)."""
        try:
            for w, group in enumerate(groups):
                try:
                    self.workers.append(_Worker(f"{w + 1}", group))
                except OSError as error:  # e.g. no file descriptor or process left
                    from choreolang.sim.engine import SimulationError

                    raise SimulationError(
                        f"cannot start simulation worker {w + 1}: {error.strerror or error}"
                    ) from None
                for i in group:
                    self.owner[i] = w
        except BaseException:
            self.close()
            raise
        self.own = [i for i, w in enumerate(self.owner) if w < 0]
        """The robots the main process steps."""
        self.local = [0] * len(roles)
        """Robot index → its index among the robots of its process."""
        for k, i in enumerate(self.own):
            self.local[i] = k
        for worker in self.workers:
            for k, i in enumerate(worker.indices):
                self.local[i] = k
        self.own_runtimes: list[RobotRuntime] = []
        self.own_offsets: list[float] = []
        """The main process's robots' runtimes and clock offsets (`hand_over`)."""
        self.began = time.monotonic()

    def boot(self, wait: bool = False) -> bool:
        """Move the workers' start along — without waiting unless `wait` — and say whether
        every one is ready for its runtimes."""
        for worker in self.workers:
            while worker.stage < 2:
                left = START_TIMEOUT_S - (time.monotonic() - self.began)
                if not wait and not worker.poller.poll(0):
                    if not worker.alive:
                        raise self._died(worker)
                    if left < 0:
                        raise self._no_answer(worker, START_TIMEOUT_S)
                    break
                reply = self._receive(worker, max(left, 0.0))
                if reply[0] == "error":
                    raise reply[1]
                if worker.stage == 0:
                    self._send(worker, self._plan_bytes)
                worker.stage += 1
        return all(worker.stage == 2 for worker in self.workers)

    def hand_over(self, runtimes: Sequence[RobotRuntime], offsets: Sequence[float]) -> None:
        """Give every (ready) worker its robots' runtimes, as they are now; `remote` holds
        what this process may still read of them."""
        self._runtimes = list(runtimes)
        self.own_runtimes = [runtimes[i] for i in self.own]
        self.own_offsets = [float(offsets[i]) for i in self.own]
        for worker in self.workers:
            group = worker.indices
            setup = (
                dump_runtimes([runtimes[i] for i in group], self._plans),
                [float(offsets[i]) for i in group],
                group,
            )
            self._send(worker, pickle.dumps(setup, PROTOCOL))
        for w, worker in enumerate(self.workers):
            reply = self._receive(worker, START_TIMEOUT_S)
            if reply[0] == "error":
                raise reply[1]
            for k, i in enumerate(worker.indices):
                self.remote[i] = RemoteRuntime(runtimes[i], self, w, k)

    def route(self, robots: Iterable[int]) -> Route:
        """Who of `robots` gets a message: the local indices of those the main process steps
        (in `own`) and, per worker, those of its robots."""
        own: list[int] = []
        theirs: list[list[int]] = [[] for _ in self.workers]
        for i in robots:
            w = self.owner[i]
            (own if w < 0 else theirs[w]).append(self.local[i])
        return own, theirs

    @property
    def pids(self) -> list[int]:
        """The workers' process ids."""
        return [w.process.pid for w in self.workers]

    # --- one step ---------------------------------------------------------------------------

    def send_step(
        self,
        t: float,
        poses: list[list[float]],
        clouds: Iterable[tuple[int, int, float, float, Any]],
        messages: Iterable[tuple[int, float, Any, Route]],
        final_s: float | None,
    ) -> tuple[list[list[float]], list[Any], list[Any]]:
        """Send every worker its robots' share of a step: `poses` of every robot; `clouds`
        (sequence, robot, arrival, stamp — robot clocks —, scan) and `messages` (sequence,
        true arrival, payload, its `route`) due; `final_s`: the plan time whose slots to
        report (None: none). The main process's share: the poses, clouds and messages of
        `step_robots` for the robots in `own`."""
        self._final_s = final_s
        n = len(self.workers)
        per_clouds: list[list[Any]] = [[] for _ in range(n + 1)]  # [-1]: the main process's
        local = self.local
        owner = self.owner
        for seq, i, arrival, stamp, cloud in clouds:
            per_clouds[owner[i]].append((seq, local[i], arrival, stamp, cloud))
        per_messages: list[list[Any]] = [[] for _ in range(n + 1)]
        for seq, arrival, msg, (own, theirs) in messages:
            if own:
                per_messages[-1].append((seq, arrival, msg, own))
            for w, mine in enumerate(theirs):
                if mine:
                    per_messages[w].append((seq, arrival, msg, mine))
        for w, worker in enumerate(self.workers):
            request = (
                _STEP,
                t,
                [poses[i] for i in worker.indices],
                pack_clouds(per_clouds[w]),
                per_messages[w],
                final_s,
            )
            self._send(worker, pickle.dumps(request, PROTOCOL))
        return [poses[i] for i in self.own], per_clouds[-1], per_messages[-1]

    def collect(self, outputs: list[StepOutput | None]) -> Failure | None:
        """Fill in the outputs of the workers' robots (and their remote modes, starts and
        slots) from their replies; the first failure (by `Failure.key`) if any raised."""
        failures = []
        for worker in self.workers:
            reply = self._receive(worker, REPLY_TIMEOUT_S)
            if reply[0] == "error":
                failures.append(reply[1])
                continue
            _, outs, modes, starts, slots = reply
            for k, i in enumerate(worker.indices):
                outputs[i] = outs[k]
                remote = self.remote[i]
                assert remote is not None
                remote.mode = modes[k]
                remote.sync.start_s = starts[k]
                remote._final = None if slots is None else (self._final_s, slots[k])
        return min(failures, key=lambda f: f.key) if failures else None

    _final_s: float | None = None

    def slot(self, where: tuple[int, int], plan_time_s: float) -> Any:
        """The slot of one worker's robot at a plan time (a request of its own)."""
        worker = self.workers[where[0]]
        self._send(worker, pickle.dumps(("slot", plan_time_s), PROTOCOL))
        reply = self._receive(worker, REPLY_TIMEOUT_S)
        if reply[0] == "error":
            raise reply[1]
        return reply[1][where[1]]

    # --- the end ----------------------------------------------------------------------------

    def finish(self) -> list[RobotRuntime] | None:
        """The runtimes as they are now — the workers' pickled back — in robot order (None
        if they were never handed over); the workers end."""
        if not self._runtimes:
            self.close()
            return None
        runtimes = list(self._runtimes)
        try:
            for worker in self.workers:
                self._send(worker, pickle.dumps((_FINISH,), PROTOCOL))
            for worker in self.workers:
                data = self._receive_bytes(worker, REPLY_TIMEOUT_S)
                back: Any = load_runtimes(data, self._plans)  # or ("error", its exception)
                if isinstance(back, tuple):
                    raise back[1]
                for i, rt in zip(worker.indices, back, strict=True):
                    runtimes[i] = rt
        finally:
            self.close()
        return runtimes

    def close(self) -> None:
        """Stop every worker (at once: closing its pipe ends it; then it is made to)."""
        for worker in self.workers:
            worker.conn.close()
        deadline = time.monotonic() + 2.0
        for worker in self.workers:
            process = worker.process
            try:
                process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()

    # --- the pipes --------------------------------------------------------------------------

    def _send(self, worker: _Worker, data: bytes) -> None:
        try:
            worker.conn.send_bytes(data)
        except (BrokenPipeError, OSError):
            raise self._died(worker) from None

    def _receive(self, worker: _Worker, timeout_s: float) -> Any:
        return loads(self._receive_bytes(worker, timeout_s))

    def _receive_bytes(self, worker: _Worker, timeout_s: float) -> bytes:
        deadline = time.monotonic() + timeout_s
        conn = worker.conn
        # select.poll: `Connection.poll` costs ~25 µs more a step in its selector.
        while not worker.poller.poll(1000.0 * min(1.0, max(0.0, deadline - time.monotonic()))):
            if not worker.alive:
                raise self._died(worker)
            if time.monotonic() >= deadline:
                raise self._no_answer(worker, timeout_s)
        try:
            data: bytes = conn.recv_bytes()
        except (EOFError, OSError):
            raise self._died(worker) from None
        return data

    def _no_answer(self, worker: _Worker, timeout_s: float) -> Exception:
        from choreolang.sim.engine import SimulationError

        return SimulationError(
            f"simulation worker {worker.name} (robots {self._names(worker)}) did not answer "
            f"within {timeout_s:g} s"
        )

    def _died(self, worker: _Worker) -> Exception:
        from choreolang.sim.engine import SimulationError

        try:
            code: int | None = worker.process.wait(1.0)
        except subprocess.TimeoutExpired:
            code = None
        how = "stopped answering" if code is None else f"died (exit code {code})"
        return SimulationError(
            f"simulation worker {worker.name} (robots {self._names(worker)}) {how}"
        )

    def _names(self, worker: _Worker) -> str:
        return ", ".join(self._roles[i] for i in worker.indices)
