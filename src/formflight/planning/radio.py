"""The message layer: every packet a drone sends, its fate on each link, what each drone holds.

Everything a drone learns about another drone reaches it here (docs/communication.md).

**Packets.** A drone broadcasts one packet per send period (``LinkSettings.send_period``,
its own clock, at planner ticks): its state estimate and the setpoint it is flying when
the tick starts (``state``, ``flown``), then what its planner decides during the tick —
its new setpoint (``plan``), its formation target and anchor, whether it travels to a new
slot, its status and tree level, and one number reported up the tree (``report``).
A packet has one fate per link: lost, or delivered after a delay.

**Links.** A planner says whose packets each drone listens to (``Links``); a link is
created, empty, the first time it is listened to. Each link draws, for each packet its
sender sends, in this order:

- *range*: lost beyond ``range`` [m] between sender and receiver when sent; between
  ``range_soft`` and ``range`` delivered with a probability falling linearly from 1 to 0;
- *bursts* (Gilbert-Elliott): the link's two-state Markov chain steps once per packet,
  good to bad with probability ``p_bad``, bad to good with ``p_good``, and the packet is
  lost with probability ``loss_good`` or ``loss_bad`` in the state it finds;
- *independent loss* (Bernoulli): lost with probability ``loss``;
- *delay*: ``delay`` plus uniform jitter in ``[0, jitter]`` [s].

A packet that arrives is delivered at the first planner tick at or after its arrival;
the receiver keeps on each link the newest by send time, and a packet older than the one
it holds is *late* (counted, discarded). With zero delay a packet reaches its receiver in
the tick it is sent, in the order the planner computes: a tick then resolves the tree
level by level, as ideal links do.

**Radio failures.** From ``send_fails[i]`` drone ``i`` sends nothing; from
``receive_fails[i]`` nothing reaches it.

The draws come from one generator seeded by the scenario, in link order, so a scenario
and seed always give the same packets. With ``LinkSettings.perfect`` no draw is made:
every packet arrives at once on every link.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Container
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError

# Packet status: in the formation; or out of it, hovering and then landing (it heard
# nothing for long enough, or was told it has been declared out).
IN_FORMATION, OUT = 0, 1
_EPS = 1e-9  # tick times are sums of floats


@dataclass(frozen=True)
class LinkParams:
    """Parameters of M links, one row each (see the module docstring for each model).

    Attributes
    ----------
    delay, jitter : ndarray (M,)
        Fixed delay and the width of the uniform jitter added to it [s].
    loss : ndarray (M,)
        Independent loss probability.
    range, range_soft : ndarray (M,)
        No delivery beyond ``range`` [m]; the probability falls linearly from
        ``range_soft`` to ``range`` (``inf`` for no limit).
    p_bad, p_good, loss_good, loss_bad : ndarray (M,)
        Gilbert-Elliott chain: transition probabilities per packet (good to bad,
        bad to good) and the loss probability in each state.
    """

    delay: np.ndarray
    jitter: np.ndarray
    loss: np.ndarray
    range: np.ndarray
    range_soft: np.ndarray
    p_bad: np.ndarray
    p_good: np.ndarray
    loss_good: np.ndarray
    loss_bad: np.ndarray

    @classmethod
    def perfect(cls, m: int) -> LinkParams:
        """M links that deliver every packet at once."""
        zero, inf = np.zeros(m), np.full(m, np.inf)
        return cls(zero, zero, zero, inf, inf, zero, np.ones(m), zero, zero)

    def rows(self, index: np.ndarray) -> LinkParams:
        """The parameters of links ``index``."""
        return LinkParams(*(getattr(self, f)[index] for f in self.__dataclass_fields__))

    @staticmethod
    def concat(parts: list[LinkParams]) -> LinkParams:
        """The links of ``parts``, one after another."""
        names = LinkParams.__dataclass_fields__
        return LinkParams(*(np.concatenate([getattr(p, f) for p in parts]) for f in names))


# The parameters of links (sender, receiver): ``resolve(sender (M,), receiver (M,))``.
Resolver = Callable[[np.ndarray, np.ndarray], LinkParams]


def _perfect_resolver(sender: np.ndarray, receiver: np.ndarray) -> LinkParams:
    return LinkParams.perfect(sender.size)


@dataclass(frozen=True)
class ContactRules:
    """How drones act on old news (``planning.hierarchy``, docs/communication.md).

    Attributes
    ----------
    extrapolate_for : float
        A follower whose parent's newest packet is at most this old [s] aims at the
        parent's last state moved on at its last velocity.
    hold_after : float
        Older than ``extrapolate_for`` and up to this [s], it holds its setpoint: hovers.
    land_after : float
        Older than this [s] (or nothing heard for this long), it leaves the formation
        (status ``OUT``), hovers ``hold_after`` more and lands at ``land_speed``.
    land_speed : float
        Descent of a drone out of the formation [m/s].
    heartbeat_timeout : float
        A drone none of whose tree neighbours has heard from it for this long [s] is
        declared silent (every packet is a heartbeat).
    neighbour_radius : float
        Drones whose formation slots are this close [m] listen to each other for the
        separation guard.
    """

    extrapolate_for: float = 0.3
    hold_after: float = 1.0
    land_after: float = 3.0
    land_speed: float = 0.3
    heartbeat_timeout: float = 0.5
    neighbour_radius: float = 3.0

    @classmethod
    def of(cls, table: object | None) -> ContactRules:
        """The rules a ``[communication]`` table sets (keys of the same names); the
        defaults without one."""
        if table is None:
            return cls()
        return cls(**{name: getattr(table, name) for name in cls.__dataclass_fields__})


@dataclass(frozen=True)
class LinkSettings:
    """Everything the message layer needs of a scenario's ``[communication]`` table.

    Attributes
    ----------
    send_period : ndarray (N,)
        Each drone's broadcast period [s]; packets go out at the first planner tick at
        or after each scheduled time.
    send_phase : ndarray (N,)
        Time of each drone's first packet [s].
    resolve : callable
        Parameters of any links ``(sender, receiver)`` (``Resolver``).
    max_delay : float
        Largest delay plus jitter any link can draw [s] (sizes the packet history).
    send_fails, receive_fails : ndarray (N,), optional
        When each drone's radio stops sending, receiving [s]; ``inf`` for never
        (the default).
    seed : int
        Seed of the draws.
    perfect : bool
        No loss, no delay, no range, every drone sending every tick, no radio failure,
        and every drone knowing every other's setpoint (the default without a
        ``[communication]`` table).
    """

    send_period: np.ndarray
    send_phase: np.ndarray
    resolve: Resolver = _perfect_resolver
    max_delay: float = 0.0
    send_fails: np.ndarray | None = None
    receive_fails: np.ndarray | None = None
    seed: int = 0
    perfect: bool = False

    @classmethod
    def ideal(cls, n_drones: int, dt_planner: float) -> LinkSettings:
        """Perfect links: every packet on every link at once, every tick."""
        never = np.full(n_drones, np.inf)
        return cls(
            np.full(n_drones, dt_planner), np.zeros(n_drones),
            send_fails=never, receive_fails=never, perfect=True,
        )  # fmt: skip


class Heard:
    """The newest packet each asked link holds, one row per link.

    A link that has held nothing has ``heard`` False, ``sent_at`` -inf, ``age`` inf,
    NaN in every float field, status ``OUT`` and level -1. Packet fields are read
    from the packets on first access, so a planner pays only for what it reads.

    Attributes
    ----------
    sender : ndarray (M,) of int
    heard : ndarray (M,) of bool
    sent_at, age : ndarray (M,)
        When the packet was sent [s], and how old it is now [s].
    state : ndarray (M, 12)
        The sender's state estimate at ``sent_at``, eq. (7).
    flown : ndarray (M, 4)
        The setpoint it was flying at ``sent_at`` [m, rad].
    plan : ndarray (M, 4)
        The setpoint its planner set at ``sent_at`` [m, rad].
    target, anchor : ndarray (M, 3)
        Its formation target, and where it stood when that target last jumped [m].
    transit : ndarray (M,) of bool
        It was on its way to a new slot.
    status, level : ndarray (M,) of int
        ``IN_FORMATION`` or ``OUT``; its level in the tree (0 the leader).
    report : ndarray (M,)
        The number it reported up the tree (the landing's largest pad error below it).
    """

    state: np.ndarray
    flown: np.ndarray
    plan: np.ndarray
    target: np.ndarray
    anchor: np.ndarray
    transit: np.ndarray
    status: np.ndarray
    level: np.ndarray
    report: np.ndarray

    def __init__(
        self,
        sender: np.ndarray,
        sent_at: np.ndarray,
        now: float,
        read: Callable[[str], np.ndarray],
        names: Container[str] = frozenset(),
    ) -> None:
        self._names = names
        self.sender = sender
        self.sent_at = sent_at
        self.heard = np.isfinite(sent_at)
        self.age = now - sent_at
        self._read = read

    def __getattr__(self, name: str) -> np.ndarray:
        # Only the packet fields reach here: the others are set in __init__.
        if name.startswith("_") or name not in self._names:
            raise AttributeError(name)
        value = self._read(name)
        setattr(self, name, value)
        return value


# Packet fields: name, width (0 for a scalar), dtype, value when nothing was heard.
# A planner may add its own (``Radio.carry``).
_FIELDS = (
    ("state", L.N_STATE, np.float64, np.nan),
    ("flown", L.N_SETPOINT, np.float64, np.nan),
    ("plan", L.N_SETPOINT, np.float64, np.nan),
    ("target", 3, np.float64, np.nan),
    ("anchor", 3, np.float64, np.nan),
    ("transit", 0, np.bool_, False),
    ("status", 0, np.int64, OUT),
    ("level", 0, np.int64, -1),
    ("report", 0, np.float64, np.nan),
)
_SENT_BY_LOOP = ("state", "flown")
Field = tuple[str, int, type, object]


def _blank(shape: tuple[int, ...], fields: tuple[Field, ...] = _FIELDS) -> dict[str, np.ndarray]:
    return {
        name: np.full(shape + ((width,) if width else ()), empty, dtype=dtype)
        for name, width, dtype, empty in fields
    }


@dataclass
class RadioStats:
    """Packet counts over links, and the ages of the data the planners acted on.

    ``sent`` counts one per packet per link listening; ``delivered`` those that
    arrived (``late`` of them after a newer one, so discarded); ``lost`` those that
    never will. Packets still in flight at the end are in ``sent`` only.
    """

    sent: int = 0
    delivered: int = 0
    lost: int = 0
    late: int = 0
    ages: list[np.ndarray] = field(default_factory=list)

    def age_summary(self) -> tuple[float, float, float]:
        """Mean, 95th percentile and largest age of the data acted on [s] (NaN if none)."""
        ages = np.concatenate(self.ages) if self.ages else np.zeros(0)
        ages = ages[np.isfinite(ages)]
        if ages.size == 0:
            return math.nan, math.nan, math.nan
        return float(ages.mean()), float(np.percentile(ages, 95)), float(ages.max())


class Radio:
    """The packets of N drones over the links their planner listens to.

    The loop calls ``begin_tick`` at each planner tick, before the planner; the
    planner calls ``listen``, ``receive`` and ``publish`` (docs/planners.md).

    Parameters
    ----------
    n_drones : int
    settings : LinkSettings, optional
        Default: perfect links at ``dt_planner``.
    dt_planner : float
        Planner period [s].
    """

    def __init__(self, n_drones: int, settings: LinkSettings | None = None,
                 dt_planner: float = 0.05) -> None:  # fmt: skip
        self.settings = s = settings or LinkSettings.ideal(n_drones, dt_planner)
        never = np.full(n_drones, np.inf)
        self._send_fails = never if s.send_fails is None else np.asarray(s.send_fails, float)
        self._receive_fails = (
            never if s.receive_fails is None else np.asarray(s.receive_fails, float)
        )
        self.n = n_drones
        self.perfect = s.perfect
        # Packets kept per sender: every packet that can still be in flight, plus two.
        shortest = float(np.min(s.send_period, initial=dt_planner))
        self._h = 2 + math.ceil((s.max_delay + 2.0 * dt_planner) / shortest)
        self._rng = np.random.default_rng([s.seed, 0xC0117])
        self._ring_sent = np.full((self._h, n_drones), -np.inf)
        self._fields: tuple[Field, ...] = _FIELDS
        self._ring = _blank((self._h, n_drones))
        self._empty = _blank(())  # a field's value in a packet not yet filled, or none held
        self._pos = np.zeros((n_drones, 3))
        self._said_status = np.full(n_drones, IN_FORMATION, dtype=np.int64)
        self._said_level = np.full(n_drones, -1, dtype=np.int64)
        self._count = np.zeros(n_drones, dtype=np.int64)  # packets sent so far
        self._next_send = np.array(s.send_phase, dtype=float)
        self._sending = np.zeros(n_drones, dtype=bool)  # sent a packet this tick
        self.time = -math.inf
        self.stats = RadioStats()
        # Links, one slot per (sender, receiver) pair ever listened to.
        self._key = np.zeros(0, dtype=np.int64)  # receiver * N + sender, per slot
        self._order = np.zeros(0, dtype=np.int64)  # slots sorted by key
        self._sorted = np.zeros(0, dtype=np.int64)  # the keys in that order
        self._sender = np.zeros(0, dtype=np.int64)
        self._receiver = np.zeros(0, dtype=np.int64)
        self._params = LinkParams.perfect(0)
        self._bad = np.zeros(0, dtype=bool)  # Gilbert-Elliott state
        self._pend_k = np.zeros((0, self._h), dtype=np.int64)
        self._pend_at = np.zeros((0, self._h))  # arrival times, inf: none in flight
        self._held_k = np.zeros(0, dtype=np.int64)
        self._held_sent = np.zeros(0)
        # A copy of each link's held packet, made only when the history is about to
        # drop it (``_save_overwritten``); until then it is read from the history.
        self._held = _blank((0,))
        self._copied = np.zeros(0, dtype=bool)  # the held packet is in ``_held``
        self._listening: object = None
        self._rows = np.zeros(0, dtype=np.int64)  # slot of each row of the links listened to
        self._active = np.zeros(0, dtype=bool)

    # -- the loop's side -------------------------------------------------------------

    def begin_tick(self, time: float, state: np.ndarray, flying: np.ndarray) -> None:
        """Send this tick's packets (state and flown setpoint) and deliver what arrives.

        Parameters
        ----------
        time : float
            The tick [s].
        state : ndarray (N, 12)
            Each drone's state estimate, eq. (7).
        flying : ndarray (N, 4)
            The setpoint each drone flies as the tick starts [m, rad].
        """
        self.time = time
        self._pos = state[:, L.POS]  # where the drones are: the range of every link sent on
        s = self.settings
        due = self._next_send <= time + _EPS
        self._sending = due & (time < self._send_fails - _EPS)
        while np.any(due):  # one packet per tick at most; the schedule keeps its phase
            self._next_send[due] += s.send_period[due]
            due = self._next_send <= time + _EPS
        senders = np.flatnonzero(self._sending)
        self._save_overwritten(senders)
        slot = self._count[senders] % self._h
        if senders.size == self.n > 0 and np.all(slot == slot[0]):
            # Every drone sends into one slot (perfect links, one period): whole rows,
            # the same values as the gather below at a fraction of its cost.
            at: Any = int(slot[0])
            sent_state, sent_flying = state, flying
            status, level = self._said_status, self._said_level
        else:
            at = (slot, senders)
            sent_state, sent_flying = state[senders], flying[senders]
            status, level = self._said_status[senders], self._said_level[senders]
        self._ring_sent[at] = time
        for name, empty in self._empty.items():
            self._ring[name][at] = empty
        self._ring["state"][at] = sent_state
        self._ring["flown"][at] = sent_flying
        # Status and level are what the drone last said, until it publishes this tick's.
        self._ring["status"][at] = status
        self._ring["level"][at] = level
        self._count[senders] += 1
        self._send(np.flatnonzero(self._active & self._sending[self._sender]))
        self._deliver()

    def messages(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Receiver, sender, sent_at, state and flown setpoint of each link listened to."""
        slots = self._rows
        heard = self._read(slots)
        return (self._receiver[slots], self._sender[slots], heard.sent_at, heard.state,
                heard.flown)  # fmt: skip

    # -- the planner's side ----------------------------------------------------------

    def listen(self, receiver: np.ndarray, sender: np.ndarray, token: object) -> None:
        """Listen on links ``sender -> receiver`` from now on (rows of later ``receive``).

        ``token`` names the link set: listening again with the same token is free. A new
        link starts empty, and takes the packet its sender sent this tick, if any.
        """
        if token is self._listening:
            return
        self._listening = token
        key = receiver.astype(np.int64) * self.n + sender.astype(np.int64)
        rows = self._lookup(key)
        missing = rows < 0
        fresh = np.zeros(0, dtype=np.int64)
        if np.any(missing):
            new_keys, first = np.unique(key[missing], return_index=True)
            start = self._key.size
            self._add(new_keys, receiver[missing][first], sender[missing][first])
            rows = self._lookup(key)
            fresh = np.arange(start, self._key.size)
        self._rows = rows
        self._active = np.zeros(self._key.size, dtype=bool)
        self._active[rows] = True
        if fresh.size:  # this tick's packets on the new links
            self._send(fresh[self._sending[self._sender[fresh]]])
            self._deliver(fresh)

    def _lookup(self, key: np.ndarray) -> np.ndarray:
        """The slot of each link key, -1 for a link not seen before."""
        if self._sorted.size == 0:
            return np.full(key.size, -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self._sorted, key), self._sorted.size - 1)
        return np.where(self._sorted[pos] == key, self._order[pos], -1)

    def receive(self, rows: np.ndarray, acted: bool = False) -> Heard:
        """The newest packet on each of links ``rows`` (of the last ``listen``).

        ``acted``: the planner acts on these packets; their ages go into the statistics.
        """
        heard = self._read(self._rows[rows])
        if acted:
            self.stats.ages.append(heard.age)
        return heard

    def holds_this_tick(self, rows: np.ndarray) -> bool:
        """Whether any of links ``rows`` (of the last ``listen``) holds a packet of this tick.

        Its planned fields are what its sender publishes later in the tick; any other
        packet a link holds is complete.
        """
        return bool(np.any(self._held_sent[self._rows[rows]] >= self.time - _EPS))

    def publish(self, drones: np.ndarray, **fields: np.ndarray | int | float | bool) -> None:
        """Fill this tick's packets of ``drones`` with what their planner decided.

        Fields: ``plan``, ``target``, ``anchor``, ``transit``, ``status``, ``level``,
        ``report`` (``Heard``), and any the planner carries (``carry``). A drone that
        sends no packet this tick publishes nothing but its status and level, which its
        next packets carry until it says otherwise.
        """
        on = self._sending[drones]
        senders = drones[on]
        slot = (self._count[senders] - 1) % self._h
        for name, value in fields.items():
            if name not in self._empty or name in _SENT_BY_LOOP:
                raise InvalidArgumentError(f"publish: no packet field {name!r}", source="radio")
            value = np.asarray(value)
            per_drone = value.ndim > 0 and value.shape[0] == drones.size
            self._ring[name][slot, senders] = value[on] if per_drone else value
            if name in ("status", "level"):
                said = self._said_status if name == "status" else self._said_level
                said[drones] = value if per_drone else value

    def carry(self, name: str, width: int, empty: float = np.nan) -> None:
        """Add a float packet field of ``width`` values (0: a scalar), ``empty`` until set.

        For what a planner of its own tells the others (``publish``, ``Heard``); packets
        already sent hold ``empty`` in it. Carrying a field again changes nothing.
        """
        if name in self._empty:
            return
        spec: Field = (name, width, np.float64, empty)
        self._fields = (*self._fields, spec)
        self._ring |= _blank((self._h, self.n), (spec,))
        self._held |= _blank((self._held_k.size,), (spec,))
        self._empty |= _blank((), (spec,))

    def can_receive(self, time: float) -> np.ndarray:
        """``(N,)`` bool: whose radio still receives at ``time``."""
        return time < self._receive_fails - _EPS

    # -- inside ----------------------------------------------------------------------

    def _add(self, keys: np.ndarray, receiver: np.ndarray, sender: np.ndarray) -> None:
        m = keys.size
        params = self.settings.resolve(sender, receiver)
        # Each new link's chain starts in its stationary distribution.
        stationary = params.p_bad / np.maximum(params.p_bad + params.p_good, 1e-300)
        bad = np.zeros(m, dtype=bool) if self.perfect else self._rng.random(m) < stationary
        self._key = np.concatenate([self._key, keys])
        self._order = np.argsort(self._key, kind="stable")
        self._sorted = self._key[self._order]
        self._sender = np.concatenate([self._sender, sender])
        self._receiver = np.concatenate([self._receiver, receiver])
        self._params = LinkParams.concat([self._params, params])
        self._bad = np.concatenate([self._bad, bad])
        self._pend_k = np.concatenate([self._pend_k, np.zeros((m, self._h), dtype=np.int64)])
        self._pend_at = np.concatenate([self._pend_at, np.full((m, self._h), np.inf)])
        self._held_k = np.concatenate([self._held_k, np.full(m, -1, dtype=np.int64)])
        self._held_sent = np.concatenate([self._held_sent, np.full(m, -np.inf)])
        self._copied = np.concatenate([self._copied, np.zeros(m, dtype=bool)])
        blank = _blank((m,), self._fields)
        self._held = {name: np.concatenate([self._held[name], blank[name]]) for name in blank}

    def _send(self, slots: np.ndarray) -> None:
        """Draw the fate of this tick's packet on each of ``slots`` (their senders sent)."""
        if slots.size == 0:
            return
        snd, rcv = self._sender[slots], self._receiver[slots]
        k = self._count[snd] - 1
        arrival = np.full(slots.size, self.time)
        if not self.perfect:
            p = self._params.rows(slots)
            m = slots.size
            d = np.linalg.norm(self._pos[snd] - self._pos[rcv], axis=1)
            u_range, u_burst, u_state, u_loss, u_jit = self._rng.random((5, m))
            falls = np.isfinite(p.range) & (p.range > p.range_soft)
            soft = np.ones(m)
            soft[falls] = (p.range[falls] - d[falls]) / (p.range[falls] - p.range_soft[falls])
            in_range = (d <= p.range) & ((d <= p.range_soft) | (u_range < soft))
            bad = self._bad[slots]
            lost_burst = u_burst < np.where(bad, p.loss_bad, p.loss_good)
            # The chain steps after each packet.
            self._bad[slots] = np.where(bad, u_state >= p.p_good, u_state < p.p_bad)
            deaf = self.time >= self._receive_fails[rcv] - _EPS
            lost = ~in_range | lost_burst | (u_loss < p.loss) | deaf
            arrival = np.where(lost, np.inf, self.time + p.delay + p.jitter * u_jit)
            self.stats.lost += int(np.count_nonzero(lost))
        self.stats.sent += slots.size
        if self.perfect:  # every packet at once: held now, nothing in flight
            self.stats.delivered += slots.size
            self._held_k[slots] = k
            self._held_sent[slots] = self.time
            self._copied[slots] = False
            return
        col = k % self._h
        self._pend_k[slots, col] = k
        self._pend_at[slots, col] = arrival

    def _deliver(self, slots: np.ndarray | None = None) -> None:
        """Hand over every packet that has arrived by now; keep the newest on each link."""
        pend = self._pend_at if slots is None else self._pend_at[slots]
        # The arrived packets as (link, column) pairs, by link: the work that follows is
        # on the packets that arrive this tick, not on every link's whole history.
        links, col = np.nonzero(pend <= self.time + _EPS)
        if links.size == 0:
            return
        if slots is not None:
            links = slots[links]
        self._pend_at[links, col] = np.inf
        # A radio that has stopped receiving takes nothing, not even what was in flight.
        deaf = self.time >= self._receive_fails[self._receiver[links]] - _EPS
        if np.any(deaf):
            self.stats.lost += int(np.count_nonzero(deaf))
            links, col = links[~deaf], col[~deaf]
            if links.size == 0:
                return
        first = np.flatnonzero(np.concatenate([[True], links[1:] != links[:-1]]))
        rows = links[first]
        newest = np.maximum.reduceat(self._pend_k[links, col], first)
        take = newest > self._held_k[rows]
        self.stats.delivered += int(links.size)
        self.stats.late += int(links.size - np.count_nonzero(take))
        rows, newest = rows[take], newest[take]
        sent = self._ring_sent[newest % self._h, self._sender[rows]]
        self._held_k[rows] = newest
        self._held_sent[rows] = sent
        self._copied[rows] = False

    def _save_overwritten(self, senders: np.ndarray) -> None:
        """Copy out the held packets that ``senders``' packets of this tick overwrite."""
        if self._held_k.size == 0 or senders.size == 0:
            return
        snd = self._sender
        # Packet k lives in slot k % H until the sender's packet k + H replaces it.
        doomed = (self._held_k >= 0) & (self._held_k == self._count[snd] - self._h)
        rows = np.flatnonzero(doomed & self._sending[snd])
        if rows.size == 0:
            return
        ring_slot = self._held_k[rows] % self._h
        for name in self._held:
            self._held[name][rows] = self._ring[name][ring_slot, snd[rows]]
        self._copied[rows] = True

    def _read(self, slots: np.ndarray) -> Heard:
        snd = self._sender[slots]
        held_k = self._held_k[slots]
        # Each packet's row in the history seen as (H * N, ...): one gather by np.take,
        # several times faster than indexing (slot, sender) with two index arrays.
        flat = held_k % self._h * self.n + snd
        copied = self._copied[slots]
        none = held_k < 0

        def read(name: str) -> np.ndarray:
            ring = self._ring[name]
            value = np.take(ring.reshape((-1, *ring.shape[2:])), flat, axis=0)
            if np.any(copied):
                value[copied] = self._held[name][slots[copied]]
            if np.any(none):
                value[none] = self._empty[name]
            return value

        return Heard(snd, self._held_sent[slots], self.time, read, self._empty)
