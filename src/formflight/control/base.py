"""The controller interface every low-level controller implements.

A controller design is a frozen object with

- ``kind``: the integer code the compiled loop dispatches on,
- ``name``: its name in scenario files and the CLI,
- ``packed()``: the flat gain vector its compiled law reads,
- ``initial_memory(state)``: its memory (integrators, filter states) ``(N, M)``
  for drones starting at ``state`` ``(N, 12)``.

The law itself is a compiled per-drone function
``law(gains, measured_state, setpoint, memory, saturated, dt, u_out)`` that
writes the input into ``u_out`` and updates ``memory`` in place; memory is
never hidden inside the controller. ``apply`` runs it over a swarm.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

LQR = 0
SMC = 1


class ControllerDesign(Protocol):
    """What the simulator needs from a designed controller."""

    @property
    def kind(self) -> int: ...

    @property
    def name(self) -> str: ...

    @property
    def memory_size(self) -> int: ...

    def packed(self) -> np.ndarray: ...

    def initial_memory(self, state: np.ndarray) -> np.ndarray: ...
