"""Generated C equals CasADi on 1,000 seeded inputs per function, every model, double and single precision.

The error of one output on one input is ``||c - ref||_inf / max(||ref||_inf, scale)``, where ``scale``
is the output's median size over the inputs: relative, except for values that cancel to far below
the output's usual size (an estimate that happens to be near zero), which are measured against that size.
"""

from __future__ import annotations

import pytest

from roughgen.checks import TOLERANCE, c_vs_casadi
from tests.conftest import MODELS, model, record

N = 1000


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", MODELS)
def test_generated_c_equals_casadi(name, precision):
    errs = c_vs_casadi(name, precision, n=N, seed=7, mdef=model(name))
    assert max(errs.values()) <= TOLERANCE[precision]
    suffix = "" if name == "sixtrack" else f"_{name}"
    record(f"c_vs_casadi_{precision}{suffix}", {"inputs_per_function": N, "max_rel_err": errs})
