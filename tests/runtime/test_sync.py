"""Start synchronisation over a simulated, lossy, late, duplicating and reordering network."""

from __future__ import annotations

import dataclasses
import heapq
import math
import random
from dataclasses import dataclass, field

import pytest
from choreo_runtime.geometry import RuntimeInputError
from choreo_runtime.sync import (
    PROTOCOL_VERSION,
    Echo,
    StartSync,
    SyncConfig,
    SyncMessage,
    SyncPhase,
)
from hypothesis import given, settings
from hypothesis import strategies as st

DIGEST = "sha256:" + "a" * 64
OTHER_DIGEST = "sha256:" + "b" * 64
PERIOD = 0.1


@dataclass
class Node:
    role: str
    sync: StartSync
    boot_s: float
    clock_offset_s: float = 0.0
    started_at_s: float | None = None  # global time of the poll that started it

    def local(self, t: float) -> float:
        return t + self.clock_offset_s


@dataclass
class Network:
    """A broadcast medium: each copy of a message is lost with probability `loss`, delayed by
    U(0, max_delay) (so messages overtake each other), and sent twice with probability `dup`."""

    loss: float
    max_delay_s: float
    dup: float
    seed: int
    nodes: dict[str, Node] = field(default_factory=dict)
    old_runtimes: set[str] = field(default_factory=set)
    """Robots running a version-1 runtime: their messages carry no protocol (version 1 on
    decoding), and they cannot read the others' (so they never see a difference)."""
    queue: list[tuple[float, int, str, object]] = field(default_factory=list)
    _seq: int = 0

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    def push(self, t: float, kind: str, data: object) -> None:
        self._seq += 1
        heapq.heappush(self.queue, (t, self._seq, kind, data))

    def add(self, node: Node, phase_s: float) -> None:
        self.nodes[node.role] = node
        self.push(node.boot_s + phase_s, "poll", node.role)

    def broadcast(self, t: float, msg: SyncMessage) -> None:
        if msg.sender in self.old_runtimes:
            msg = dataclasses.replace(msg, protocol=1)
        for role in self.nodes:
            if role == msg.sender:
                continue
            copies = 2 if self.rng.random() < self.dup else 1
            for _ in range(copies):
                if self.rng.random() < self.loss:
                    continue
                self.push(t + self.rng.uniform(0.0, self.max_delay_s), "deliver", (role, msg))

    def run(self, t_end: float) -> None:
        while self.queue and self.queue[0][0] <= t_end:
            t, _, kind, data = heapq.heappop(self.queue)
            if kind == "poll":
                node = self.nodes[data]  # type: ignore[index]
                msg = node.sync.poll(node.local(t))
                if node.sync.phase == SyncPhase.STARTED and node.started_at_s is None:
                    node.started_at_s = t
                if msg is not None:
                    self.broadcast(t, msg)
                self.push(t + PERIOD, "poll", node.role)
            else:
                role, msg = data  # type: ignore[misc]
                node = self.nodes[role]
                if role in self.old_runtimes:
                    msg = dataclasses.replace(msg, protocol=PROTOCOL_VERSION)
                if t >= node.boot_s:  # nobody listens before the program runs
                    node.sync.on_message(node.local(t), msg)


def fleet(
    n, loss, max_delay, dup, seed, boots=None, digests=None, offsets=None, phases=None, old=()
):
    roles = [f"R{i + 1}" for i in range(n)]
    net = Network(loss, max_delay, dup, seed, old_runtimes=set(old))
    for i, role in enumerate(roles):
        digest = (digests or {}).get(role, DIGEST)
        node = Node(
            role,
            StartSync(role, roles, digest),
            (boots or [0.0] * n)[i],
            (offsets or {}).get(role, 0.0),
        )
        net.add(node, (phases or [0.0] * n)[i])
    return net, roles


networks = dict(
    loss=st.floats(0.0, 0.3),
    max_delay=st.floats(0.0, 0.5),
    dup=st.floats(0.0, 0.3),
    seed=st.integers(0, 2**31),
)


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(2, 4),
    boots=st.lists(st.floats(0.0, 3.0), min_size=4, max_size=4),
    phases=st.lists(st.floats(0.0, PERIOD), min_size=4, max_size=4),
    **networks,
)
def test_everyone_starts_at_the_same_instant(n, boots, phases, loss, max_delay, dup, seed):
    net, roles = fleet(n, loss, max_delay, dup, seed, boots=boots[:n], phases=phases[:n])
    net.run(40.0)
    starts = [net.nodes[r].sync.start_s for r in roles]
    assert all(net.nodes[r].sync.phase == SyncPhase.STARTED for r in roles), [
        net.nodes[r].sync.status for r in roles
    ]
    assert max(starts) - min(starts) <= 0.010  # type: ignore[operator]
    for r in roles:
        node = net.nodes[r]
        # It started at its first poll at or after the agreed instant, not before.
        assert node.sync.start_s <= node.started_at_s < node.sync.start_s + PERIOD + 1e-9
        # The instant is the latest proposal: nobody's proposal is later.
        assert node.sync.proposal_s <= node.sync.start_s


@settings(max_examples=20, deadline=None)
@given(n=st.integers(2, 4), missing=st.integers(0, 3), **networks)
def test_nobody_starts_while_a_robot_is_missing(n, missing, loss, max_delay, dup, seed):
    missing %= n
    late_boot = 15.0
    boots = [late_boot if i == missing else 0.0 for i in range(n)]
    net, roles = fleet(n, loss, max_delay, dup, seed, boots=boots)
    net.run(late_boot)
    absent = roles[missing]
    for r in roles:
        node = net.nodes[r]
        assert node.started_at_s is None and node.sync.start_s is None
        if r != absent:
            assert absent in node.sync.waiting_for
            assert absent in node.sync.status
    # Once it runs, everyone starts, no earlier than four seconds after it booted.
    net.run(late_boot + 30.0)
    for r in roles:
        node = net.nodes[r]
        assert node.sync.phase == SyncPhase.STARTED, node.sync.status
        assert node.sync.start_s >= late_boot + 4.0


@settings(max_examples=20, deadline=None)
@given(n=st.integers(3, 4), odd=st.integers(0, 3), **networks)
def test_a_differing_plan_stops_everyone_naming_the_robot(n, odd, loss, max_delay, dup, seed):
    odd_role = f"R{odd % n + 1}"
    net, roles = fleet(n, loss, max_delay, dup, seed, digests={odd_role: OTHER_DIGEST})
    net.run(30.0)
    for r in roles:
        sync = net.nodes[r].sync
        assert net.nodes[r].started_at_s is None and sync.phase == SyncPhase.REFUSED
        assert sync.culprits == (odd_role,), (r, sync.refusal)
        assert f"plan digest mismatch: {odd_role} runs a different plan" in sync.refusal


def test_with_two_robots_a_digest_mismatch_names_both():
    net, roles = fleet(2, 0.0, 0.05, 0.0, 1, digests={"R2": OTHER_DIGEST})
    net.run(10.0)
    for r in roles:
        sync = net.nodes[r].sync
        assert sync.phase == SyncPhase.REFUSED and sync.culprits == ("R1", "R2")
        assert "R1" in sync.refusal and "R2" in sync.refusal


@settings(max_examples=20, deadline=None)
@given(n=st.integers(3, 4), odd=st.integers(0, 3), **networks)
def test_an_old_runtime_stops_everyone_naming_the_robot(n, odd, loss, max_delay, dup, seed):
    # A robot whose runtime predates the formation hold would drive on through a hold.
    odd_role = f"R{odd % n + 1}"
    net, roles = fleet(n, loss, max_delay, dup, seed, old={odd_role})
    net.run(30.0)
    others = ", ".join(r for r in roles if r != odd_role)
    reason = (
        f"runtime protocol mismatch: {odd_role} runs a different runtime (protocol 1) "
        f"than {others} (protocol {PROTOCOL_VERSION})"
    )
    for r in roles:
        sync = net.nodes[r].sync
        assert net.nodes[r].started_at_s is None and sync.start_s is None
        assert sync.phase == SyncPhase.REFUSED and sync.refusal == reason, (r, sync.refusal)
        # The old robot cannot tell by itself: it refuses because the others told it why.
        assert sync.culprits == (() if r == odd_role else (odd_role,))


def test_with_two_robots_a_protocol_mismatch_names_both_with_their_versions():
    net, _ = fleet(2, 0.0, 0.05, 0.0, 1, old={"R2"})
    net.run(10.0)
    sync = net.nodes["R1"].sync
    assert sync.phase == SyncPhase.REFUSED and sync.culprits == ("R1", "R2")
    assert sync.refusal == (
        f"runtime protocol mismatch, robots disagree: R1 protocol {PROTOCOL_VERSION}; R2 protocol 1"
    )
    assert net.nodes["R2"].sync.phase == SyncPhase.REFUSED
    assert net.nodes["R2"].sync.refusal == sync.refusal


@pytest.mark.parametrize(
    ("digests", "old", "reason"),
    [
        ({"R3": OTHER_DIGEST}, {"R3"}, "plan digest mismatch: R3 runs a different plan"),
        ({}, {"R3"}, "runtime protocol mismatch: R3 runs a different runtime"),
        ({}, set(), "clock check failed: R3's clock"),
    ],
)
def test_digest_is_named_before_protocol_and_protocol_before_clocks(digests, old, reason):
    # R3's clock is 200 ms off in every case. (An old R3 itself, which cannot see protocols,
    # names its clock: it refuses before it hears why the others do.)
    net, _ = fleet(3, 0.0, 0.005, 0.0, 1, digests=digests, offsets={"R3": 0.2}, old=old)
    net.run(10.0)
    for r in ("R1", "R2"):
        assert net.nodes[r].sync.refusal.startswith(reason), (r, net.nodes[r].sync.refusal)


def test_a_message_with_no_protocol_version_is_refused_as_input():
    sync = StartSync("R1", ["R1", "R2"], DIGEST)
    for bad in (0, True, 2.0, "2"):
        with pytest.raises(RuntimeInputError, match="protocol must be a version number"):
            sync.on_message(0.0, SyncMessage("R2", 0.0, DIGEST, protocol=bad))  # type: ignore[arg-type]
    assert sync.refusal is None


def test_one_message_is_checked_once_for_all_recipients_and_refused_by_each_if_bad():
    r1, r3 = (StartSync(r, ["R1", "R2", "R3"], DIGEST) for r in ("R1", "R3"))
    good = SyncMessage("R2", 1, DIGEST)
    r1.on_message(1.01, good)
    assert good._checked_sent_s == 1.0  # remembered by the first recipient, as a float
    assert good == dataclasses.replace(good)  # not a field: no part of the message's value
    r3.on_message(1.02, good)
    assert [r._last_from["R2"] for r in (r1, r3)] == [Echo("R2", 1.0, 1.01), Echo("R2", 1.0, 1.02)]
    bad = SyncMessage("R2", math.inf, DIGEST)
    for sync in (r1, r3):
        with pytest.raises(RuntimeInputError, match="sent_at_s"):
            sync.on_message(1.1, bad)
        assert sync._last_from["R2"].sent_at_s == 1.0


def test_echoes_are_broadcast_in_the_order_of_the_senders_names():
    roles = ["R1", "R2", "R10", "B"]
    sync = StartSync("R1", roles, DIGEST)
    for k, sender in enumerate(["R10", "B", "R2"]):
        sync.on_message(0.5 + k, SyncMessage(sender, 0.1 * k, DIGEST))
    message = sync.poll(5.0)
    assert message is not None
    assert message.echoes == (Echo("B", 0.1, 1.5), Echo("R10", 0.0, 0.5), Echo("R2", 0.2, 2.5))


@settings(max_examples=20, deadline=None)
@given(
    n=st.integers(3, 4),
    odd=st.integers(0, 3),
    sign=st.sampled_from([-1.0, 1.0]),
    loss=st.floats(0.0, 0.3),
    max_delay=st.floats(0.0, 0.020),
    dup=st.floats(0.0, 0.3),
    seed=st.integers(0, 2**31),
)
def test_a_clock_50_ms_off_is_named_and_nobody_starts(n, odd, sign, loss, max_delay, dup, seed):
    odd_role = f"R{odd % n + 1}"
    net, roles = fleet(n, loss, max_delay, dup, seed, offsets={odd_role: sign * 0.050})
    net.run(30.0)
    for r in roles:
        sync = net.nodes[r].sync
        assert net.nodes[r].started_at_s is None and sync.start_s is None
        assert sync.phase == SyncPhase.REFUSED
        assert sync.culprits == (odd_role,), (r, sync.refusal)
        assert "clock check failed" in sync.refusal and odd_role in sync.refusal


@settings(max_examples=10, deadline=None)
@given(n=st.integers(2, 4), offset=st.floats(-0.010, 0.010), **networks)
def test_small_or_uncertain_clock_offsets_do_not_stop_the_start(
    n, offset, loss, max_delay, dup, seed
):
    # 10 ms is within the limit; delays up to 0.5 s leave the estimate uncertain (±250 ms),
    # which is no reason to refuse. The start instants differ by the clock offset only.
    net, roles = fleet(n, loss, max_delay, dup, seed, offsets={"R1": offset})
    net.run(40.0)
    for r in roles:
        assert net.nodes[r].sync.phase == SyncPhase.STARTED, net.nodes[r].sync.status
    global_starts = [net.nodes[r].sync.start_s - net.nodes[r].clock_offset_s for r in roles]
    assert max(global_starts) - min(global_starts) <= abs(offset) + 1e-9


def test_the_clock_estimate_follows_the_ntp_formula():
    sync = StartSync("R1", ["R1", "R2"], DIGEST)
    first = sync.poll(10.0)
    assert first is not None
    # R2's clock is 0.25 s ahead. Our message left at 10.0 and took 0.03 s: R2 got it at
    # 10.28 on its clock, answered at 10.33 (its clock) and that took 0.01 s: back at 10.09.
    reply = SyncMessage("R2", 10.33, DIGEST, (Echo("R1", 10.0, 10.28),))
    sync.on_message(10.09, reply)
    est = sync.clock_estimate("R2")
    assert est is not None
    # offset = ((10.28 - 10.0) + (10.33 - 10.09)) / 2 = 0.26 (true 0.25, within ±0.02)
    assert est.offset_s == pytest.approx(0.26)
    assert est.uncertainty_s == pytest.approx(0.02)  # round trip 0.04 = 0.09 - 0.05
    assert sync.culprits == ("R1", "R2")
    assert "differ by +260 ms" in sync.refusal


def test_a_refusal_is_passed_on_with_its_reason():
    sync = StartSync("R1", ["R1", "R2", "R3"], DIGEST)
    sync.poll(0.0)
    sync.on_message(
        0.05,
        SyncMessage(
            "R2", 0.04, DIGEST, (), None, "R2 refuses to start: R2 is 0.42 m from its start slot"
        ),
    )
    assert sync.phase == SyncPhase.REFUSED
    assert "R2 is 0.42 m from its start slot" in sync.refusal


def agreed_pair() -> tuple[StartSync, StartSync, float]:
    """Two robots that have agreed on a start instant and not reached it; the time."""
    a, b = (StartSync(r, ["R1", "R2"], DIGEST) for r in ("R1", "R2"))
    t = 0.0
    while a.phase != SyncPhase.AGREED or b.phase != SyncPhase.AGREED:
        for sender, receiver in ((a, b), (b, a)):
            msg = sender.poll(t)
            if msg is not None:
                receiver.on_message(t + 0.001, msg)
        t = round(t + 0.1, 9)
    assert a.start_s is not None and t < a.start_s - 1.0
    return a, b, t


def test_an_agreed_robot_starts_on_a_message_at_the_start_instant_and_hears_refusals():
    a, _, t = agreed_pair()
    start = a.start_s
    a.on_message(start - 0.01, SyncMessage("R2", start - 0.02, DIGEST))
    assert a.phase == SyncPhase.AGREED
    a.on_message(start, SyncMessage("R2", start - 0.01, DIGEST))  # no poll needed
    assert a.phase == SyncPhase.STARTED
    a, _, t = agreed_pair()
    a.on_message(t, SyncMessage("R2", t, DIGEST, (), None, "R2 refuses to start: stopped"))
    assert a.phase == SyncPhase.REFUSED and a.refusal == "R2 refuses to start: stopped"


def test_messages_from_ourselves_and_strangers_are_ignored():
    sync = StartSync("R1", ["R1", "R2"], DIGEST)
    sync.on_message(0.0, SyncMessage("R1", 0.0, OTHER_DIGEST))
    sync.on_message(0.0, SyncMessage("X9", 0.0, OTHER_DIGEST))
    assert sync.refusal is None and sync.unknown_senders == ["X9"]


@pytest.mark.parametrize("offset_s,refused", [(0.045, True), (0.035, False), (-0.045, True)])
def test_the_clock_limit_is_20_ms_beyond_half_the_best_round_trip(offset_s, refused):
    sync = StartSync("R1", ["R1", "R2"], DIGEST)
    sync.poll(0.0)
    # A 40 ms round trip (uncertainty 20 ms), symmetric, so the estimate is exact: it is
    # refused only if |offset| - 20 ms > 20 ms.
    t2 = 0.020 + offset_s
    sync.on_message(0.040, SyncMessage("R2", t2, DIGEST, (Echo("R1", 0.0, t2),)))
    est = sync.clock_estimate("R2")
    assert est.offset_s == pytest.approx(offset_s) and est.uncertainty_s == pytest.approx(0.020)
    assert (sync.refusal is not None) == refused


def test_a_peer_that_comes_back_to_our_digest_is_no_longer_a_problem():
    # The tallies behind the verdict follow a value that changes, both ways.
    sync = StartSync("R1", ["R1", "R2", "R3"], DIGEST)
    sync.poll(0.0)
    sync.on_message(0.01, SyncMessage("R2", 0.0, OTHER_DIGEST))
    assert sync.culprits == ("R1", "R2")  # a tie: both named
    sync.on_message(0.02, SyncMessage("R3", 0.01, DIGEST))
    assert sync.culprits == ("R2",)  # the minority
    sync.on_message(0.03, SyncMessage("R2", 0.02, DIGEST))
    assert sync.culprits == () and sync.refusal is None
    sync.on_message(0.04, SyncMessage("R3", 0.03, OTHER_DIGEST))
    assert sync.culprits == ("R3",)  # now R3 is the odd one out


def test_a_better_clock_sample_clears_a_violation():
    sync = StartSync("R1", ["R1", "R2"], DIGEST)
    sync.poll(0.0)
    # First sample: R2 seems 45 ms ahead with a 40 ms round trip: in violation.
    sync.on_message(0.040, SyncMessage("R2", 0.065, DIGEST, (Echo("R1", 0.0, 0.065),)))
    assert sync.culprits == ("R1", "R2")
    sync.poll(1.0)
    # A round trip of 2 ms showing no offset at all: the better sample is the estimate.
    sync.on_message(1.002, SyncMessage("R2", 1.001, DIGEST, (Echo("R1", 1.0, 1.001),)))
    assert sync.clock_estimate("R2").uncertainty_s == pytest.approx(0.001)
    assert sync.culprits == () and sync.refusal is None


def test_every_echo_of_our_messages_is_a_clock_sample_and_no_other_is():
    sync = StartSync("R1", ["R1", "R2", "R3"], DIGEST)
    sync.poll(0.0)
    echoes = (Echo("R3", 0.0, 0.01), Echo("R1", 0.0, 0.01), Echo("R1", 0.0, 0.02))
    msg = SyncMessage("R2", 0.03, DIGEST, echoes)
    assert msg.echoes_of("R1") == echoes[1:] and msg.echoes_of("R4") == ()
    assert msg == SyncMessage("R2", 0.03, DIGEST, echoes)  # the index is no field
    sync.on_message(0.04, msg)
    assert sync.clock_estimate("R2").samples == 2
    assert sync.clock_estimate("R3") is None


def test_the_sync_is_finished_once_everyone_has_said_it_started():
    sync = StartSync("R1", ["R1", "R2"], DIGEST, SyncConfig(min_clock_samples=1))
    sync.poll(0.0)
    sync.on_message(0.01, SyncMessage("R2", 0.005, DIGEST, (Echo("R1", 0.0, 0.005),)))
    proposal = sync.poll(0.1)  # proposed when the sample came in: now + 4 s
    assert proposal is not None and proposal.proposal_s == pytest.approx(4.01)
    sync.on_message(0.11, SyncMessage("R2", 0.105, DIGEST, (), 4.0))
    assert sync.start_s == pytest.approx(4.01)
    assert sync.poll(4.1) is not None and sync.started and not sync.finished
    sync.on_message(4.15, SyncMessage("R2", 4.14, DIGEST, (), 4.0, started=True))
    assert sync.finished and sync.poll(4.2) is None
