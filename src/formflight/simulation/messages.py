"""Delivery of the drones' broadcasts over a planner's links: the one place that fills
``Inbox.messages``.

Every drone broadcasts, at every planner tick, its state estimate and the
setpoint it is flying. Links here are ideal: on every link the receiver holds
the sender's broadcast of this very tick. A link model (range, delay, loss,
a sending rate of its own) changes what this module delivers, and when, but
not what a planner reads.
"""

from __future__ import annotations

import numpy as np

from formflight.planning.base import NO_MESSAGES, Links, Messages


def ideal_delivery(links: Links, time: float, state: np.ndarray, flying: np.ndarray) -> Messages:
    """Each link's sender's broadcast of this tick, delivered at once.

    Parameters
    ----------
    links : Links
        Whose broadcasts each drone listens to (``Planner.links``).
    time : float
        The tick [s]: every message is sent, and received, now.
    state : ndarray (N, 12)
        Each drone's state estimate, eq. (7).
    flying : ndarray (N, 4)
        The setpoint each drone is flying ``[x, y, z, yaw]`` [m, rad].

    Returns
    -------
    Messages
        One row per link, in the order of ``links``.
    """
    if links.size == 0:
        return NO_MESSAGES
    return Messages(
        receiver=links.receiver,
        sender=links.sender,
        sent_at=np.full(links.size, time),
        state=state[links.sender],
        setpoint=flying[links.sender],
    )
