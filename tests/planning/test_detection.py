"""The failure detector: what it calls anomalous, and its latency."""

from __future__ import annotations

import numpy as np
import pytest

from formflight.dynamics import layout as L
from formflight.planning.detection import DetectorSettings, FailureDetector, climb_rate, tilt


def _state(theta: float = 0.0, phi: float = 0.0, z: float = 3.0, vz_body: float = 0.0):
    x = np.zeros((1, L.N_STATE))
    x[0, L.THETA], x[0, L.PHI], x[0, L.Z], x[0, L.VZ] = theta, phi, z, vz_body
    return x


SETPOINT = np.array([[0.0, 0.0, 3.0, 0.0]])


def test_tilt_and_climb_rate_are_the_closed_forms() -> None:
    x = _state(theta=0.3, phi=-0.4, vz_body=2.0)
    assert tilt(x)[0] == pytest.approx(np.arccos(np.cos(0.3) * np.cos(0.4)))
    # Level, body z down: a positive vz is a descent of the same speed, eq. (5).
    assert climb_rate(_state(vz_body=2.0))[0] == pytest.approx(-2.0)


def test_it_fires_after_the_latency_of_an_unbroken_anomaly() -> None:
    det = FailureDetector(DetectorSettings(tilt=0.6, latency=0.2), 1)
    hits = []
    for k in range(20):
        t = 0.05 * k
        x = _state(theta=0.8 if t >= 0.3 else 0.0)  # tips over at 0.3 s
        if det.update(t, x, SETPOINT).size:
            hits.append(t)
    assert hits == [pytest.approx(0.5)]  # 0.3 s + 0.2 s, once


def test_a_break_in_the_anomaly_restarts_the_latency() -> None:
    det = FailureDetector(DetectorSettings(tilt=0.6, latency=0.2), 1)
    tilts = [0.8, 0.8, 0.8, 0.0, 0.8, 0.8, 0.8, 0.8, 0.8]  # a dip at 0.15 s
    fired = [det.update(0.05 * k, _state(theta=a), SETPOINT).size for k, a in enumerate(tilts)]
    assert fired == [0, 0, 0, 0, 0, 0, 0, 0, 1]  # 0.2 s + 0.2 s


def test_below_the_setpoint_is_anomalous_only_while_sinking() -> None:
    det = FailureDetector(DetectorSettings(altitude_drop=0.3, descent_speed=0.5), 1)
    low = SETPOINT + [0.0, 0.0, 1.0, 0.0]  # 1 m below its setpoint
    assert not det.anomalous(_state(vz_body=-0.8), low)[0]  # climbing behind (take-off)
    assert not det.anomalous(_state(vz_body=0.3), low)[0]  # sinking slowly
    assert det.anomalous(_state(vz_body=0.8), low)[0]  # falling
    assert not det.anomalous(_state(vz_body=0.8), SETPOINT)[0]  # sinking on its setpoint
