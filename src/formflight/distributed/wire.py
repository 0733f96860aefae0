"""The messages between the coordinator and the agent hosts: a fixed, versioned binary layout.

A message is a header and a number of float64 arrays, little-endian, with no
text and no pickling, so any language can read it:

- header (``HEADER``, 32 bytes): magic ``b"FFDA"``, layout version (uint16),
  message kind (uint16), host number (uint32; ``EVERY_HOST`` for a message
  every host gets alike), tick number (uint32), phase number (uint32),
  simulated time (float64 [s]), number of arrays (uint32);
- each array: rows and columns (two uint32), then rows x columns float64 values,
  C order. Integer data (drone indices, link rows, status codes) travel as
  float64, exact below 2**53.

What each kind's arrays are, in order, is in ``formflight.distributed.agent``.
A message of another magic or version is refused with ``WireError``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from formflight.errors import FormflightError

MAGIC = b"FFDA"
VERSION = 1
HEADER = struct.Struct("<4sHHIIIdI")
SHAPE = struct.Struct("<II")
# The host number of a message to every host.
EVERY_HOST = 2**32 - 1

# Message kinds. The real-time mode's (``distributed.realtime``): START (the clock's
# epoch), STATE (a tick's measurements and packets, to a host), ANSWER (a host's tick)
# and STATS (a host's timing record, asked for at the end).
HELLO, PHASE, DONE, STOP, EVENTS, START, STATE, ANSWER, STATS = 1, 2, 3, 4, 5, 6, 7, 8, 9
KIND_NAMES = {HELLO: "hello", PHASE: "phase", DONE: "done", STOP: "stop", EVENTS: "events",
              START: "start", STATE: "state", ANSWER: "answer", STATS: "stats"}  # fmt: skip


class WireError(FormflightError):
    """A message that is not one of ours, or of another layout version."""


@dataclass(frozen=True)
class Message:
    """One message: its header fields and its arrays."""

    kind: int
    host: int
    tick: int
    phase: int
    time: float
    arrays: tuple[np.ndarray, ...] = ()


def encode(msg: Message) -> bytes:
    """The bytes of ``msg``; each array is sent as a 2-D float64 array."""
    parts = [HEADER.pack(MAGIC, VERSION, msg.kind, msg.host, msg.tick, msg.phase, msg.time,
                         len(msg.arrays))]  # fmt: skip
    for a in msg.arrays:
        a2 = np.ascontiguousarray(a, dtype="<f8")
        a2 = a2.reshape(a2.shape[0] if a2.ndim else 1, -1) if a2.ndim != 2 else a2
        parts.append(SHAPE.pack(*a2.shape))
        parts.append(a2.tobytes())
    return b"".join(parts)


def decode(data: bytes | memoryview) -> Message:
    """The message in ``data``; its arrays are 2-D float64 (views are copied).

    Raises
    ------
    WireError
        Wrong magic or version, or a truncated message.
    """
    buf = memoryview(data)
    if len(buf) < HEADER.size:
        raise WireError(f"message of {len(buf)} bytes: shorter than the header")
    magic, version, kind, host, tick, phase, time, count = HEADER.unpack_from(buf, 0)
    if magic != MAGIC:
        raise WireError(f"not a formflight message (magic {bytes(magic)!r})")
    if version != VERSION:
        raise WireError(f"message layout version {version}, this side reads {VERSION}")
    at = HEADER.size
    arrays = []
    for _ in range(count):
        if at + SHAPE.size > len(buf):
            raise WireError("truncated message: an array header is missing")
        rows, cols = SHAPE.unpack_from(buf, at)
        at += SHAPE.size
        size = rows * cols * 8
        if at + size > len(buf):
            raise WireError("truncated message: an array is cut short")
        arrays.append(np.frombuffer(buf[at : at + size], dtype="<f8").reshape(rows, cols).copy())
        at += size
    if at != len(buf):
        raise WireError(f"{len(buf) - at} bytes after the last array")
    return Message(kind, host, tick, phase, time, tuple(arrays))
