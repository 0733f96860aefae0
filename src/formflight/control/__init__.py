"""Low-level controllers: LQR with integral action and SMC with a PD outer loop."""

from formflight.control.base import ControllerDesign
from formflight.control.laws import apply
from formflight.control.lqr import LQRIntegralGains, design_lqr_integral
from formflight.control.smc import SMCPDGains, design_smc_pd

__all__ = [
    "ControllerDesign",
    "LQRIntegralGains",
    "SMCPDGains",
    "apply",
    "design_lqr_integral",
    "design_smc_pd",
]
