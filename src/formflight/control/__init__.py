"""Low-level controllers: LQR with integral action, SMC with a PD outer loop, a cascaded
PID, and the registry through which a law of your own joins them in the compiled loop."""

from formflight.control.base import ControllerDesign
from formflight.control.laws import apply
from formflight.control.lqr import LQRIntegralGains, design_lqr_integral
from formflight.control.pid import PIDGains, design_pid  # registers "pid"
from formflight.control.registry import LawDesign, controller_names, register_controller
from formflight.control.smc import SMCPDGains, design_smc_pd

__all__ = [
    "ControllerDesign",
    "LQRIntegralGains",
    "LawDesign",
    "PIDGains",
    "SMCPDGains",
    "apply",
    "controller_names",
    "design_lqr_integral",
    "design_pid",
    "design_smc_pd",
    "register_controller",
]
