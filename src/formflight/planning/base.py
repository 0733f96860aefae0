"""The high-level controller (planner) interface: what the loop gives a planner, and takes.

A planner runs at the planner rate and returns each drone's setpoint. It sees
only what each drone would have: its ``Inbox``, one row per drone, filled by
the simulator from that drone's own state and the messages it received.

Everything ``simulation.run`` uses of a planner is a member of ``Planner``:

- ``links``, read before every tick: whose broadcasts each drone listens to.
  The loop delivers, on each link, the sender's newest broadcast into the
  receiver's ``Inbox.messages`` (ideal links: every broadcast arrives at once;
  a message layer with range, delay and loss replaces only that delivery).
- ``setpoints(inbox)``, once per tick: ``(N, 4)`` setpoints for the next
  planner period. The loop reads the array before the next call, so a
  planner may reuse it.
- ``events``, read once, after the last tick: the planner's decisions
  (failure notices, slot moves), merged into ``SimResult.events``.

``PlannerBase`` gives the defaults (no links, no events), so a planner that
only computes setpoints from its own drones' states writes just ``setpoints``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError
from formflight.planning.radio import Radio

if TYPE_CHECKING:
    from formflight.result import Event

_INDEX = np.zeros(0, dtype=np.int64)


def _indices(name: str, values: object) -> np.ndarray:
    array = np.asarray(values)
    if array.size == 0:
        return _INDEX
    if array.ndim != 1 or not np.issubdtype(array.dtype, np.integer):
        raise InvalidArgumentError(f"links: {name}: a 1-D array of drone indices expected")
    return array.astype(np.int64, copy=False)


@dataclass(frozen=True)
class Links:
    """Directed links ``sender -> receiver``: whose broadcasts each drone listens to.

    Parameters
    ----------
    receiver, sender : array_like (M,) of int
        Drone indices; link ``m`` carries drone ``sender[m]``'s broadcasts to
        drone ``receiver[m]``. A drone needs no link to itself: its own state
        is in ``Inbox.own_state``.

    Examples
    --------
    >>> import numpy as np
    >>> from formflight.planning.base import Links
    >>> ring = Links.undirected([(0, 1), (1, 2), (2, 0)])
    >>> ring.size
    6
    >>> ring.laplacian(3)[0]
    array([ 2., -1., -1.])
    """

    receiver: np.ndarray = field(default_factory=lambda: _INDEX)
    sender: np.ndarray = field(default_factory=lambda: _INDEX)

    def __post_init__(self) -> None:
        receiver = _indices("receiver", self.receiver)
        sender = _indices("sender", self.sender)
        if receiver.shape != sender.shape:
            raise InvalidArgumentError(
                f"links: {receiver.size} receivers but {sender.size} senders"
            )
        if np.any(receiver == sender):
            raise InvalidArgumentError("links: a drone linked to itself (it knows its own state)")
        object.__setattr__(self, "receiver", receiver)
        object.__setattr__(self, "sender", sender)

    @classmethod
    def undirected(cls, edges: Sequence[tuple[int, int]] | np.ndarray) -> Links:
        """Both directions of every edge ``(i, j)`` of an undirected graph."""
        pairs = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        return cls(
            np.concatenate([pairs[:, 0], pairs[:, 1]]),
            np.concatenate([pairs[:, 1], pairs[:, 0]]),
        )

    @property
    def size(self) -> int:
        """Number of links M."""
        return int(self.receiver.size)

    def check(self, n_drones: int) -> None:
        """Raise ``InvalidArgumentError`` unless every index names one of ``n_drones`` drones."""
        for name, index in (("receiver", self.receiver), ("sender", self.sender)):
            if index.size and (index.min() < 0 or index.max() >= n_drones):
                raise InvalidArgumentError(
                    f"links: {name}: a drone index outside 0..{n_drones - 1}"
                )

    def laplacian(self, n_drones: int) -> np.ndarray:
        """Graph Laplacian ``(N, N)``: in-degree on the diagonal, -1 per link ``(i, j)``.

        Row ``i`` weighs what drone ``i`` hears: ``(L x)_i = sum_j (x_i - x_j)``
        over its senders ``j``. Symmetric when every link goes both ways.
        """
        lap = np.zeros((n_drones, n_drones))
        np.add.at(lap, (self.receiver, self.sender), -1.0)
        np.add.at(lap, (self.receiver, self.receiver), 1.0)
        return lap


NO_LINKS = Links()


@dataclass(frozen=True)
class Messages:
    """The newest broadcast each drone holds on each of its links, one row per link.

    Attributes
    ----------
    receiver, sender : ndarray (M,) of int
        The link each message came over (``Links``).
    sent_at : ndarray (M,)
        When the sender broadcast it [s]; its age is ``Inbox.time - sent_at``.
    state : ndarray (M, 12)
        The sender's state estimate at ``sent_at``, eq. (7).
    setpoint : ndarray (M, 4)
        The setpoint ``[x, y, z, yaw]`` the sender was flying at ``sent_at``
        [m, rad]: the one it set at its previous tick (its start pose at t = 0).
    """

    receiver: np.ndarray = field(default_factory=lambda: _INDEX)
    sender: np.ndarray = field(default_factory=lambda: _INDEX)
    sent_at: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state: np.ndarray = field(default_factory=lambda: np.zeros((0, L.N_STATE)))
    setpoint: np.ndarray = field(default_factory=lambda: np.zeros((0, L.N_SETPOINT)))

    @property
    def size(self) -> int:
        """Number of messages M."""
        return int(self.receiver.size)


NO_MESSAGES = Messages()


@dataclass(frozen=True)
class Inbox:
    """What every drone knows at a planner tick, one row per drone.

    Attributes
    ----------
    time : float
        Planner tick time [s].
    own_state : ndarray (N, 12)
        Each drone's own state estimate, eq. (7).
    messages : Messages
        What each drone heard on its links (``Planner.links``) by the start of the
        tick: state and flown setpoint of the newest packet on each; none by default.
    radio : planning.radio.Radio
        The message layer, for what drones tell each other during the tick
        (``listen``, ``receive``, ``publish``); built by hand, perfect links.

    Examples
    --------
    A drone's messages are the rows whose ``receiver`` is that drone;
    ``per_drone`` sums a value over them, which is how a vectorised planner
    reads its neighbours:

    >>> import numpy as np
    >>> from formflight.planning.base import Inbox, Links, Messages
    >>> links = Links.undirected([(0, 1), (1, 2)])
    >>> heard = Messages(links.receiver, links.sender, np.zeros(4),
    ...                  np.zeros((4, 12)), np.zeros((4, 4)))
    >>> Inbox(0.0, np.zeros((3, 12)), heard).per_drone(np.ones(4))
    array([1., 2., 1.])
    """

    time: float
    own_state: np.ndarray
    messages: Messages = NO_MESSAGES
    radio: Radio = None  # type: ignore[assignment]  # set in __post_init__

    def __post_init__(self) -> None:
        if self.radio is None:
            # Built by hand: perfect links, this tick's packets (flown setpoints unknown).
            radio = Radio(self.n_drones)
            flying = np.full((self.n_drones, L.N_SETPOINT), np.nan)
            radio.begin_tick(self.time, self.own_state, flying)
            object.__setattr__(self, "radio", radio)

    @property
    def n_drones(self) -> int:
        """Number of drones N."""
        return int(self.own_state.shape[0])

    def per_drone(self, values: np.ndarray) -> np.ndarray:
        """Per drone ``(N, ...)``, the sum of ``values`` ``(M, ...)`` over its messages."""
        values = np.asarray(values, dtype=float)
        out = np.zeros((self.n_drones, *values.shape[1:]))
        np.add.at(out, self.messages.receiver, values)
        return out


@runtime_checkable
class Planner(Protocol):
    """A high-level controller: links and inbox in, setpoints and events out.

    The members are all that ``simulation.run`` uses of a planner (see the
    module docstring for when it reads each). ``PlannerBase`` gives
    ``links`` and ``events`` their defaults.
    """

    @property
    def links(self) -> Links:
        """Whose broadcasts each drone listens to, read before every tick."""
        ...

    @property
    def events(self) -> Sequence[Event]:
        """The planner's decisions (``Event`` records), read after the last tick."""
        ...

    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """Setpoints ``(N, 4)`` ``[x, y, z, yaw]`` [m, rad] for the next planner period."""
        ...


class PlannerBase(ABC):
    """A ``Planner`` with no links and no events: subclasses write ``setpoints``.

    ``links`` and ``events`` are plain attributes here, so a subclass may
    assign its own (``self.events = []``) or define them as properties.
    """

    links: Links = NO_LINKS
    events: Sequence[Event] = ()

    @abstractmethod
    def setpoints(self, inbox: Inbox) -> np.ndarray:
        """Setpoints ``(N, 4)`` ``[x, y, z, yaw]`` [m, rad] for the next planner period."""
