"""A controller table's defaults are its design function's: Python and TOML cannot disagree."""

from __future__ import annotations

import inspect

import pytest

from formflight.control.lqr import design_lqr_integral
from formflight.control.smc import design_smc_pd
from formflight.io.schema import LQRSpec, SMCSpec


@pytest.mark.parametrize(
    ("design", "spec"), [(design_lqr_integral, LQRSpec), (design_smc_pd, SMCSpec)]
)
def test_every_option_a_table_shares_with_its_design_has_the_same_default(design, spec):
    # Options Python requires (the LQR weights q and r) have no default to disagree with.
    options = inspect.signature(design).parameters
    shared = [
        name
        for name in spec.model_fields
        if name in options and options[name].default is not inspect.Parameter.empty
    ]
    assert len(shared) >= 2  # the tables and the designs do share options
    table = spec()
    for name in shared:
        default = options[name].default
        value = list(default) if isinstance(default, tuple) else default
        assert getattr(table, name) == value, name


def test_the_lqr_defaults_are_the_reference_model_with_a_20_m_s_clamp():
    # The values scenario files have always used (docs/control.md).
    assert LQRSpec().integral_error == "reference_model"
    assert LQRSpec().integral_limit == 20.0
