"""Compiler settings shared by every compiled function.

Fast-math without ``nnan``/``ninf`` (the loop must still see a NaN to report a
diverged drone) and without ``reassoc`` (so one drone computes the same bits
alone as inside a batch).
"""

FASTMATH = {"nsz", "arcp", "contract"}
