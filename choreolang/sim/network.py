"""A simulated Wi-Fi network between the robots, and their clocks.

Every broadcast (sync messages, state broadcasts) is sent to every other robot separately: each
copy is lost with probability `loss`, otherwise delivered after `delay_s` plus a uniformly
random jitter in [0, `jitter_s`] (so copies may overtake each other), and with probability
`duplication` delivered a second time with its own jitter. Draws come from one seeded
generator, so a run is reproducible.

Each robot has a clock offset: its clock reads true time + offset. The engine hands every
runtime its own clock's times, exactly as rospy time on a robot whose NTP is off by that much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

Payload = TypeVar("Payload")


@dataclass(frozen=True)
class NetworkConfig:
    """The network's imperfections (defaults: a good Wi-Fi, 5 ms, nothing lost)."""

    delay_s: float = 0.005
    """Fixed part of the one-way delay."""
    jitter_s: float = 0.0
    """Width of the uniformly random part of the delay."""
    loss: float = 0.0
    """Probability that one copy of a message is lost."""
    duplication: float = 0.0
    """Probability that a delivered copy arrives twice."""

    def __post_init__(self) -> None:
        for name in ("delay_s", "jitter_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"network {name} must be a number ≥ 0, got {value!r}")
        for name in ("loss", "duplication"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value < 1.0):
                raise ValueError(f"network {name} must be a probability in [0, 1), got {value!r}")


class Delivery(NamedTuple, Generic[Payload]):
    """One copy of a message arriving: at true time `t_s`, for robot `recipient`."""

    t_s: float
    recipient: str
    sender: str
    payload: Payload


class _Batch(Generic[Payload]):
    """The copies of one broadcast still in flight."""

    __slots__ = ("_arrivals", "first", "payload", "recipients", "sender", "sequence")

    def __init__(
        self,
        sequence: int,
        sender: str,
        payload: Payload,
        recipients: list[str],
        arrivals: NDArray[np.float64] | float,
    ) -> None:
        """`arrivals`: each copy's arrival time, or one time for all."""
        self.sequence = sequence
        self.sender = sender
        self.payload = payload
        self.recipients = recipients
        if isinstance(arrivals, float):
            self._arrivals: NDArray[np.float64] | None = None
            self.first = arrivals
        else:
            self._arrivals = arrivals
            self.first = float(arrivals.min())

    @property
    def arrivals(self) -> NDArray[np.float64]:
        """Each copy's arrival time."""
        if self._arrivals is None:
            self._arrivals = np.full(len(self.recipients), self.first)
        return self._arrivals


class Network(Generic[Payload]):
    """Messages in flight, delivered in order of arrival (ties in order of sending)."""

    def __init__(self, config: NetworkConfig | None = None, seed: int = 0) -> None:
        self.config = config or NetworkConfig()
        self.rng = np.random.default_rng(seed)
        self._batches: list[_Batch[Payload]] = []
        self._sequence = 0
        self.sent = 0
        self.lost = 0
        self.duplicated = 0

    def broadcast(self, t_s: float, sender: str, recipients: list[str], payload: Payload) -> None:
        """Send `payload` from `sender` at true time `t_s` to each of `recipients`."""
        cfg = self.config
        n = len(recipients)
        if n == 0:
            return
        self.sent += n
        if not (cfg.loss > 0.0 or cfg.jitter_s > 0.0 or cfg.duplication > 0.0):
            # A perfect network: every copy arrives at once, after the delay.
            arrival = t_s + cfg.delay_s
            self._batches.append(_Batch(self._sequence, sender, payload, recipients, arrival))
            self._sequence += 1
            return
        arrivals = np.full(n, t_s + cfg.delay_s)
        lost, jitter, dup, dup_jitter = self.rng.random((4, n))
        arrivals += jitter * cfg.jitter_s
        kept = lost >= cfg.loss
        twice = kept & (dup < cfg.duplication)
        self.lost += int(n - kept.sum())
        self.duplicated += int(twice.sum())
        index = np.concatenate([np.nonzero(kept)[0], np.nonzero(twice)[0]])
        arrivals = np.concatenate(
            [arrivals[kept], t_s + cfg.delay_s + dup_jitter[twice] * cfg.jitter_s]
        )
        recipients = [recipients[i] for i in index]
        if not recipients:
            return
        self._batches.append(_Batch(self._sequence, sender, payload, recipients, arrivals))
        self._sequence += 1

    def due(self, t_s: float) -> list[Delivery[Payload]]:
        """Every copy arriving at or before true time `t_s`, in order of arrival."""
        return [
            Delivery(t, recipient, sender, payload)
            for t, sender, payload, recipients in self.due_together(t_s)
            for recipient in recipients
        ]

    def due_together(self, t_s: float) -> list[tuple[float, str, Payload, list[str]]]:
        """`due`, with copies of one message arriving at once together: (arrival, sender,
        payload, recipients), in order of arrival."""
        limit = t_s + 1e-12
        if self.config.jitter_s == 0.0:
            # Every copy of a broadcast arrives at once, and broadcasts arrive in the order
            # they were sent: the due ones are a prefix of the list, already in order.
            k = 0
            batches = self._batches
            while k < len(batches) and batches[k].first <= limit:
                k += 1
            due, self._batches = batches[:k], batches[k:]
            return [(b.first, b.sender, b.payload, b.recipients) for b in due]
        return [(d.t_s, d.sender, d.payload, [d.recipient]) for d in self._due_one_by_one(limit)]

    def _due_one_by_one(self, limit: float) -> list[Delivery[Payload]]:
        keys: list[tuple[NDArray[np.float64], int, NDArray[np.int64]]] = []
        sources: list[_Batch[Payload]] = []
        waiting: list[_Batch[Payload]] = []
        for batch in self._batches:
            if batch.first > limit:
                waiting.append(batch)
                continue
            now = batch.arrivals <= limit
            index = np.nonzero(now)[0]
            keys.append((batch.arrivals[index], batch.sequence, index))
            sources.append(batch)
            if len(index) < len(batch.arrivals):
                later = np.nonzero(~now)[0]
                rest = _Batch(
                    batch.sequence,
                    batch.sender,
                    batch.payload,
                    [batch.recipients[i] for i in later],
                    batch.arrivals[later],
                )
                waiting.append(rest)
        self._batches = waiting
        if not keys:
            return []
        arrival = np.concatenate([k[0] for k in keys])
        sequence = np.concatenate([np.full(len(k[2]), k[1]) for k in keys])
        which = np.concatenate([np.full(len(k[2]), b) for b, k in enumerate(keys)])
        copy = np.concatenate([k[2] for k in keys])
        order = np.lexsort((copy, sequence, arrival))
        out = []
        for o in order.tolist():
            batch = sources[which[o]]
            out.append(
                Delivery(float(arrival[o]), batch.recipients[copy[o]], batch.sender, batch.payload)
            )
        return out

    @property
    def in_flight(self) -> int:
        """Copies not yet delivered."""
        return sum(len(b.recipients) for b in self._batches)
