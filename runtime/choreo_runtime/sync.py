"""Network test and start synchronisation (thesis ch. 3, figs. 3.2–3.3), with agreement on the
plan digest and the runtime protocol and a clock check, as a message-driven state machine.

Every robot broadcasts one `SyncMessage` at 10 Hz (the thesis's /sync topic) and feeds every
message it receives, with its arrival time, to `StartSync.on_message`. Nothing here reads a
clock or sleeps: times are the caller's (each robot's own clock, e.g. rospy time).

The protocol, per robot:

1. **Network test.** Each message carries an `Echo` of the latest message received from every
   other robot (its sender, its `sent_at_s` and when it arrived). When robot A receives a
   message from B that echoes one of A's own messages, A knows that A hears B and B hears A —
   the thesis's "message returned with the role appended". The test is done when every other
   robot has echoed us.
2. **Plan digest.** Every message carries the sender's plan digest. A robot that hears a digest
   different from its own refuses to start; its refusal names the robot(s) whose plan is the
   odd one out (the minority once enough robots are heard; both sides while it is a tie).
   Because every robot must hear every other before it can start, a single differing plan
   stops every robot, even with no refusal message getting through.
3. **Runtime protocol.** Every message also carries the sender's `PROTOCOL_VERSION` (on the
   wire, a message without one is version 1: a runtime from before the field existed). A
   robot that hears a version different from its own refuses exactly as for a digest, naming
   the odd one(s) out and their versions. A robot running an older runtime cannot check this
   itself, but it never starts either: the others refuse, so they never propose, and it hears
   their refusal and passes it on. One reason is given, the first that applies, in this order:
   plan digest, then protocol, then clocks. A robot that was not updated usually carries an
   old plan too, and a new plan is the first thing to copy to it; a clock problem says
   nothing about the software and is reported once the robots agree on what to run.
4. **Clock check.** An echo gives an NTP-style sample of the peer's clock offset: with t1 our
   send time, t2 the peer's receive time, t3 the peer's send time and t4 our receive time,
   offset = ((t2 − t1) + (t3 − t4)) / 2 and round trip = (t4 − t1) − (t3 − t2); the estimate
   is the sample with the smallest round trip seen, and its uncertainty half that round trip.
   A peer is in violation when |offset| − uncertainty > 20 ms. An uncertain estimate is never
   by itself a reason to refuse. The robot to blame: if a robot is in violation with more than
   half of its peers, it is its own clock that is off; otherwise the peers in violation (with
   two robots, both are named: nobody can tell which clock is wrong).
5. **Proposal.** Once the network test is done, at least `min_clock_samples` samples exist for
   every peer, nothing is wrong and the caller has no hold on the start (no pose or LIDAR yet),
   the robot proposes "now + 4 s" and repeats that one value in all its messages.
6. **Agreement.** The start instant is the latest of all proposals — it does not depend on the
   order in which messages arrive. A robot starts at its first `poll` at or after it, unless by
   then it has heard a refusal. A refusing robot keeps broadcasting its reason, so the others
   refuse too and say why. A started robot keeps broadcasting (its echoes and proposal may
   still be missing elsewhere) until it has heard every other robot say it has started.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, ClassVar, Dict, List, Mapping, Optional, Sequence, Set, Tuple, TypeVar

from .geometry import RuntimeInputError, check_time
from .records import record

PROTOCOL_VERSION = 2
"""The version of what the robots of a formation expect of each other at run time; robots
whose versions differ refuse to start. Raise it whenever a runtime's behaviour towards its
teammates changes so that an older one would do the wrong thing next to it.

1. The start synchronisation: network test, plan digest, clock check (a message without a
   ``protocol`` field is version 1).
2. The formation hold (the state broadcast's ``hold_from`` / ``resume_at``: every robot
   freezes its plan clock while one stops) and teammates placed by their pose broadcasts
   (``plan_pose`` at ``pose_t``). A version-1 robot ignores holds: it would drive on while
   the others wait.
"""

_V = TypeVar("_V")


def is_protocol_version(value: object) -> bool:
    """Whether `value` can be a `SyncMessage.protocol`: a whole number >= 1."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


@record
class Echo:
    """The latest message the echoing robot received from `role`: that message's own send time
    (in `role`'s clock) and the arrival time (in the echoing robot's clock)."""

    role: str
    sent_at_s: float
    received_at_s: float


@dataclass(frozen=True)
class SyncMessage:
    """One broadcast on /sync. Times are in the sender's clock."""

    sender: str
    sent_at_s: float
    digest: str
    echoes: Tuple[Echo, ...] = ()
    proposal_s: Optional[float] = None
    """The sender's proposed start instant, once it has made one (it never changes)."""
    refusal: Optional[str] = None
    """Why the sender refuses to start, if it does."""
    started: bool = False
    """The sender has started: once every robot has heard that from every other, the
    broadcasts stop."""
    protocol: int = PROTOCOL_VERSION
    """The sender's runtime protocol version (`PROTOCOL_VERSION` of its runtime)."""

    _echo_index: ClassVar[Optional[Dict[str, Tuple[Echo, ...]]]] = None
    """`echoes_of`'s index, set on the instance at its first call (a class variable: not a
    field of the message)."""
    _checked_sent_s: ClassVar[Optional[float]] = None
    """`sent_at_s` as `StartSync.on_message` checked it, together with `protocol`; set on the
    instance by the first recipient that checked them, so that the others need not (the
    message is immutable: what was valid for one recipient is valid for all)."""

    def echoes_of(self, role: str) -> Tuple[Echo, ...]:
        """The echoes of `role`'s messages, in order (one, from a well-formed sender). A
        broadcast reaches every robot of the formation, and each looks for its own echo: the
        index by role is made on the first call and kept on the message (not a field: it
        takes no part in comparisons), so that every recipient finds its echo at once."""
        index = self._echo_index
        if index is None:
            echoes = self.echoes
            index = {echo.role: (echo,) for echo in echoes}
            if len(index) != len(echoes):  # a role echoed more than once: all, in order
                index = {}
                for echo in echoes:
                    index[echo.role] = (*index.get(echo.role, ()), echo)
            object.__setattr__(self, "_echo_index", index)
        return index.get(role, ())


@dataclass(frozen=True)
class SyncConfig:
    """Parameters of the start synchronisation."""

    period_s: float = 0.1
    """Broadcast period (thesis: 10 Hz)."""
    start_delay_s: float = 4.0
    """A proposal is "now + this" (thesis: four seconds)."""
    clock_tolerance_s: float = 0.020
    """Largest clock offset accepted beyond the estimate's uncertainty."""
    min_clock_samples: int = 3
    """Clock samples needed from every peer before proposing."""
    late_start_tolerance_s: float = 0.5
    """If the start instant is only known this long after it passed, the robot refuses rather
    than lunging after a formation that already left."""


@record
class ClockEstimate:
    """A peer's clock relative to ours: offset = peer clock − our clock (s)."""

    offset_s: float
    uncertainty_s: float
    """Half the smallest round trip seen."""
    samples: int


class SyncPhase:
    """The phases of `StartSync`, in order (plus `REFUSED`, which can follow any but STARTED)."""

    NETWORK_TEST = "network_test"
    PROPOSED = "proposed"
    AGREED = "agreed"
    STARTED = "started"
    REFUSED = "refused"


def _recount(counts: Dict[_V, int], old: Optional[_V], new: _V) -> None:
    """One robot's value changed from `old` (None: not heard before) to `new`."""
    if old is not None:
        left = counts[old] - 1
        if left:
            counts[old] = left
        else:
            del counts[old]
    counts[new] = counts.get(new, 0) + 1


def _short(digest: str) -> str:
    head, sep, tail = digest.partition(":")
    return head + sep + tail[:12] if sep else digest[:19]


def _ms(seconds: float) -> str:
    return "{:+.0f} ms".format(seconds * 1000.0)


class StartSync:
    """One robot's side of the network test and start synchronisation (see module docstring).

    Feed it `on_message(t, msg)` for every received message and call `poll(t)` every control
    step; `poll` returns the message to broadcast when one is due. `start_s` is the agreed
    start instant (own clock) once known; `phase` says where the robot is; `refusal` why it
    will not start.

    A message costs the same however many robots there are (a fleet of N delivers N − 1 of
    them to each robot every period): what decides the course — how many robots hold each
    digest and protocol, whose clocks are in violation, who has given enough samples — is
    kept up to date as messages arrive, the state machine is advanced only by a message that
    changed one of them (or that arrives once the agreed instant has come), a message's own
    fields are checked by its first recipient only (it is one immutable object for all), and
    the texts of a refusal are made only when asked for while there is one.
    """

    def __init__(
        self,
        role: str,
        roles: Sequence[str],
        digest: str,
        config: Optional[SyncConfig] = None,
    ) -> None:
        if role not in roles:
            raise ValueError(
                "role {!r} is not one of the plan's roles {}".format(role, list(roles))
            )
        self.role = role
        self.roles = tuple(roles)
        self.peers = tuple(r for r in self.roles if r != role)
        self._peer_set = frozenset(self.peers)
        self.digest = digest
        self.config = config or SyncConfig()
        self.phase = SyncPhase.NETWORK_TEST
        self.proposal_s: Optional[float] = None
        self.start_s: Optional[float] = None
        self.unknown_senders: List[str] = []
        self._last_from: Dict[str, Echo] = {}
        """peer → the echo of its latest message (its sent_at, our arrival time), for our
        next broadcast; echoed in `_echo_order`."""
        self._echo_order = tuple(sorted(self.peers))
        self._digests: Dict[str, str] = {}
        self._protocols: Dict[str, int] = {}
        self._proposals: Dict[str, float] = {}
        self._peer_refusals: Dict[str, str] = {}
        self._best: Dict[str, Tuple[float, float]] = {}  # peer -> (round trip, offset)
        self._samples: Dict[str, int] = {}
        self._local_refusal: Optional[str] = None
        self._late_refusal: Optional[str] = None
        self._last_broadcast_s: Optional[float] = None
        self._peers_started: Set[str] = set()
        # The verdict (culprits, text) from digests, protocols and clocks, recomputed only
        # after a change: a large fleet delivers many messages per step and most change nothing.
        self._verdict: Optional[Tuple[Tuple[str, ...], str]] = None
        self._verdict_stale = False
        # What decides whether there is a verdict at all, kept as the messages arrive so that
        # a message costs the same however many robots there are: how many robots (ourselves
        # included) hold each digest and each protocol, which peers' clocks are in violation,
        # and how many peers have given enough clock samples.
        self._digest_counts: Dict[str, int] = {digest: 1}
        self._protocol_counts: Dict[int, int] = {PROTOCOL_VERSION: 1}
        self._clock_bad: Set[str] = set()
        self._sampled_enough = 0
        self.hold_reason: Optional[str] = None

    # --- inputs ---------------------------------------------------------------------------

    def on_message(self, t_s: float, msg: SyncMessage) -> None:
        """A message received at `t_s` (own clock). Duplicates, reordering and messages from
        ourselves (a topic echoes our own) are all fine."""
        if not isinstance(msg, SyncMessage):
            raise RuntimeInputError(
                "sync message must be a SyncMessage, got {}".format(type(msg).__name__)
            )
        t_s = check_time("sync message arrival time", t_s)
        sender = msg.sender
        if sender == self.role:
            return
        if sender not in self._peer_set:
            if sender not in self.unknown_senders:
                self.unknown_senders.append(sender)
            return
        protocol = msg.protocol
        sent = msg._checked_sent_s
        if sent is None:
            sent = check_time("sync message sent_at_s", msg.sent_at_s)
            if not is_protocol_version(protocol):
                raise RuntimeInputError(
                    "sync message protocol must be a version number >= 1, got {!r}".format(protocol)
                )
            object.__setattr__(msg, "_checked_sent_s", sent)
        previous = self._last_from.get(sender)
        if previous is None or sent > previous.sent_at_s:
            self._last_from[sender] = Echo(sender, sent, t_s)  # echoed in our next broadcast
        if msg.started:
            self._peers_started.add(sender)
        if self.phase == SyncPhase.STARTED:
            return  # our echoes still help the others; nothing else can change our course
        # Whether this message changed what decides the course (`_advance`): every change
        # is followed by an `_advance` (here, or in `poll` for its hold), so until the next
        # one `_advance` would do again what it did last time — nothing — but start once
        # the agreed instant has come.
        changed = False
        old_digest = self._digests.get(sender)
        if old_digest != msg.digest:
            self._digests[sender] = msg.digest
            _recount(self._digest_counts, old_digest, msg.digest)
            self._verdict_stale = changed = True
        old_protocol = self._protocols.get(sender)
        if old_protocol != protocol:
            self._protocols[sender] = protocol
            _recount(self._protocol_counts, old_protocol, protocol)
            self._verdict_stale = changed = True
        if msg.proposal_s is not None and sender not in self._proposals:
            self._proposals[sender] = check_time("sync proposal", msg.proposal_s)
            changed = True
        if msg.refusal:
            self._peer_refusals[sender] = msg.refusal
            changed = True
        for echo in msg.echoes_of(self.role):
            if self._clock_sample(sender, echo.sent_at_s, echo.received_at_s, sent, t_s):
                changed = True
        if changed or (
            self.phase == SyncPhase.AGREED and self.start_s is not None and t_s >= self.start_s
        ):
            self._advance(t_s)

    def _clock_sample(self, peer: str, t1: float, t2: float, t3: float, t4: float) -> bool:
        """Take a clock sample; whether it changed what decides the course: the peers with
        enough samples, or those whose clocks are in violation."""
        round_trip = (t4 - t1) - (t3 - t2)
        isfinite = math.isfinite
        if not (isfinite(t1) and isfinite(t2) and isfinite(t3)) or round_trip < -1e-6:
            return False  # not a reply to anything we sent: ignore rather than trust
        offset = 0.5 * ((t2 - t1) + (t3 - t4))
        samples = self._samples[peer] = self._samples.get(peer, 0) + 1
        changed = False
        if samples == self.config.min_clock_samples:
            self._sampled_enough += 1
            changed = True
        best = self._best.get(peer)
        if best is None or round_trip < best[0]:
            uncertain = max(round_trip, 0.0)
            self._best[peer] = (uncertain, offset)
            # `_clock_problem`'s test, on the same numbers as its `clock_estimate`
            bad = abs(offset) - 0.5 * uncertain > self.config.clock_tolerance_s
            if bad != (peer in self._clock_bad):
                if bad:
                    self._clock_bad.add(peer)
                else:
                    self._clock_bad.discard(peer)
                changed = True
            self._verdict_stale = True
        return changed

    def refuse(self, reason: str) -> None:
        """Refuse to start for a reason of our own (off the start slot, in error, stopped by
        the operator). Ignored once started."""
        if self.phase != SyncPhase.STARTED and self._local_refusal is None:
            self._local_refusal = "{} refuses to start: {}".format(self.role, reason)
            self.phase = SyncPhase.REFUSED

    def poll(self, t_s: float, hold_reason: Optional[str] = None) -> Optional[SyncMessage]:
        """Advance the state machine to `t_s`; the message to broadcast if one is due.

        `hold_reason` (e.g. "no pose yet") keeps the robot from proposing for now.
        """
        t_s = check_time("sync poll time", t_s)
        self.hold_reason = hold_reason
        self._advance(t_s)
        if self.finished:
            return None  # everyone has started: nobody needs our messages any more
        last = self._last_broadcast_s
        # 0.9: a 10 Hz caller with a little jitter still broadcasts on every step.
        if last is not None and t_s - last < 0.9 * self.config.period_s:
            return None
        self._last_broadcast_s = t_s
        last_from = self._last_from
        echoes = tuple([last_from[peer] for peer in self._echo_order if peer in last_from])
        return SyncMessage(
            self.role,
            t_s,
            self.digest,
            echoes,
            self.proposal_s,
            self.refusal,
            self.phase == SyncPhase.STARTED,
            PROTOCOL_VERSION,
        )

    # --- state ----------------------------------------------------------------------------

    def _advance(self, t_s: float) -> None:
        if self.phase == SyncPhase.STARTED:
            return
        if self._refuses():
            self.phase = SyncPhase.REFUSED
            return
        cfg = self.config
        if self.phase == SyncPhase.NETWORK_TEST:
            ready = self._sampled_enough == len(self.peers) or cfg.min_clock_samples <= 0
            if ready and self.hold_reason is None:
                self.proposal_s = t_s + cfg.start_delay_s
                self.phase = SyncPhase.PROPOSED
        # only peers' proposals are kept: all are in when there are as many as peers
        if self.phase == SyncPhase.PROPOSED and len(self._proposals) == len(self.peers):
            assert self.proposal_s is not None
            start = max([self.proposal_s] + [self._proposals[p] for p in self.peers])
            if t_s > start + cfg.late_start_tolerance_s:
                self._late_refusal = (
                    "{} refuses to start: the start instant was agreed {:.2f} s after it had "
                    "passed (messages too slow)".format(self.role, t_s - start)
                )
                self.phase = SyncPhase.REFUSED
                return
            self.start_s = start
            self.phase = SyncPhase.AGREED
        if self.phase == SyncPhase.AGREED:
            assert self.start_s is not None
            if t_s >= self.start_s:
                self.phase = SyncPhase.STARTED

    @property
    def started(self) -> bool:
        """True once the agreed start instant has been reached (by a `poll`)."""
        return self.phase == SyncPhase.STARTED

    @property
    def finished(self) -> bool:
        """Started, and heard every other robot say it has: nothing is left to do (`poll`
        returns None from now on)."""
        # only peers are ever added to `_peers_started`
        return self.phase == SyncPhase.STARTED and len(self._peers_started) == len(self.peers)

    @property
    def verified(self) -> Tuple[str, ...]:
        """Peers that have echoed us: both directions of the link work."""
        return tuple(p for p in self.peers if self._samples.get(p, 0) > 0)

    @property
    def waiting_for(self) -> Tuple[str, ...]:
        """Peers the robot still waits for in its current phase."""
        if self.phase == SyncPhase.NETWORK_TEST:
            need = self.config.min_clock_samples
            return tuple(p for p in self.peers if self._samples.get(p, 0) < need)
        if self.phase == SyncPhase.PROPOSED:
            return tuple(p for p in self.peers if p not in self._proposals)
        return ()

    def clock_estimate(self, peer: str) -> Optional[ClockEstimate]:
        """Our estimate of `peer`'s clock, or None before the first sample."""
        best = self._best.get(peer)
        if best is None:
            return None
        return ClockEstimate(best[1], 0.5 * best[0], self._samples[peer])

    def _has_problem(self) -> bool:
        """Whether there is a verdict (`_current_verdict` is not None), without making it:
        the robots heard so far differ in digest or protocol, or a clock is in violation."""
        return (
            len(self._digest_counts) > 1 or len(self._protocol_counts) > 1 or bool(self._clock_bad)
        )

    def _refuses(self) -> bool:
        """Whether `refusal` is not None (before the start), without making its text."""
        return (
            self._local_refusal is not None
            or self._has_problem()
            or self._late_refusal is not None
            or bool(self._peer_refusals)
        )

    def _current_verdict(self) -> Optional[Tuple[Tuple[str, ...], str]]:
        if not self._has_problem():
            return None
        if self._verdict_stale or self._verdict is None:
            self._verdict = (
                self._digest_problem() or self._protocol_problem() or self._clock_problem()
            )
            self._verdict_stale = False
        return self._verdict

    @property
    def culprits(self) -> Tuple[str, ...]:
        """The robots named as the cause of a refusal (digest first, then protocol, then
        clocks); () if none."""
        verdict = self._current_verdict()
        return verdict[0] if verdict is not None else ()

    @property
    def refusal(self) -> Optional[str]:
        """Why this robot will not start, in words a person can act on; None if it may."""
        if self.phase == SyncPhase.STARTED:
            return None
        if self._local_refusal is not None:
            return self._local_refusal
        verdict = self._current_verdict()
        if verdict is not None:
            return verdict[1]
        if self._late_refusal is not None:
            return self._late_refusal
        for peer in sorted(self._peer_refusals):
            # Verbatim: every refusal already names its robot, and a text that grew at each hop
            # could grow without end between two robots passing it back and forth.
            return self._peer_refusals[peer]
        return None

    def _digest_problem(self) -> Optional[Tuple[Tuple[str, ...], str]]:
        return self._disagreement(
            "plan digest mismatch", "plan", self._digests, self.digest, _short
        )

    def _protocol_problem(self) -> Optional[Tuple[Tuple[str, ...], str]]:
        return self._disagreement(
            "runtime protocol mismatch",
            "runtime",
            self._protocols,
            PROTOCOL_VERSION,
            "protocol {}".format,
        )

    def _disagreement(
        self,
        title: str,
        thing: str,
        heard: Mapping[str, _V],
        own: _V,
        show: Callable[[_V], str],
    ) -> Optional[Tuple[Tuple[str, ...], str]]:
        """(culprits, text) if the robots heard so far do not all have the same value (their
        digest, their protocol): the minority once there is one, else everyone who differs
        from us and ourselves."""
        known: Dict[str, _V] = dict(heard)
        known[self.role] = own
        groups: Dict[_V, List[str]] = {}
        for role in self.roles:
            if role in known:
                groups.setdefault(known[role], []).append(role)
        if len(groups) <= 1:
            return None
        sizes = sorted((len(members) for members in groups.values()), reverse=True)
        if sizes[0] > sizes[1]:
            majority = max(groups, key=lambda v: len(groups[v]))
            odd = tuple(r for r in self.roles if r in known and known[r] != majority)
            odd_values = sorted({show(known[r]) for r in odd})
            text = "{}: {} {} a different {} ({}) than {} ({})".format(
                title,
                ", ".join(odd),
                "runs" if len(odd) == 1 else "run",
                thing,
                ", ".join(odd_values),
                ", ".join(groups[majority]),
                show(majority),
            )
            return odd, text
        parts = [
            "{} {}".format(", ".join(members), show(v))
            for v, members in sorted(groups.items(), key=lambda kv: kv[1])
        ]
        odd = tuple(r for r in self.roles if r in known and known[r] != own)
        culprits = tuple(sorted(set(odd) | {self.role}))
        return culprits, "{}, robots disagree: {}".format(title, "; ".join(parts))

    def _clock_problem(self) -> Optional[Tuple[Tuple[str, ...], str]]:
        limit = self.config.clock_tolerance_s
        bad = []
        for peer in self.peers:
            est = self.clock_estimate(peer)
            if est is not None and abs(est.offset_s) - est.uncertainty_s > limit:
                bad.append((peer, est))
        if not bad:
            return None
        tail = " (limit {:.0f} ms beyond the estimate's uncertainty)".format(limit * 1000.0)
        if len(self.peers) == 1:
            peer, est = bad[0]
            return (
                tuple(sorted((self.role, peer))),
                "clock check failed: the clocks of {} and {} differ by {} (±{:.0f} ms){}".format(
                    self.role, peer, _ms(est.offset_s), est.uncertainty_s * 1000.0, tail
                ),
            )
        if len(bad) > len(self.peers) / 2.0:
            diffs = ", ".join("{} from {}'s".format(_ms(-est.offset_s), peer) for peer, est in bad)
            return (
                (self.role,),
                "clock check failed: {}'s clock is off — it differs by {}{}".format(
                    self.role, diffs, tail
                ),
            )
        names = tuple(peer for peer, _ in bad)
        diffs = "; ".join(
            "{}'s clock differs by {} (±{:.0f} ms) from {}'s".format(
                peer, _ms(est.offset_s), est.uncertainty_s * 1000.0, self.role
            )
            for peer, est in bad
        )
        return names, "clock check failed: {}{}".format(diffs, tail)

    @property
    def status(self) -> str:
        """One line for a person: what the robot is waiting for, or why it refuses."""
        if self.phase == SyncPhase.REFUSED:
            return self.refusal or "refused"
        if self.phase == SyncPhase.NETWORK_TEST:
            waiting = self.waiting_for
            if waiting:
                return "network test: waiting for {}".format(", ".join(waiting))
            if self.hold_reason:
                return "network test done; not proposing yet: {}".format(self.hold_reason)
            return "network test done"
        if self.phase == SyncPhase.PROPOSED:
            return "proposed a start; waiting for proposals from {}".format(
                ", ".join(self.waiting_for)
            )
        if self.phase == SyncPhase.AGREED:
            return "start agreed at {:.3f}".format(self.start_s or 0.0)
        return "started at {:.3f}".format(self.start_s or 0.0)
