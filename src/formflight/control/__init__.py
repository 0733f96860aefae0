"""Low-level controllers: LQR with integral action (and, later, SMC-PD)."""

from formflight.control.base import ControllerDesign
from formflight.control.laws import apply
from formflight.control.lqr import LQRIntegralGains, design_lqr_integral

__all__ = ["ControllerDesign", "LQRIntegralGains", "apply", "design_lqr_integral"]
