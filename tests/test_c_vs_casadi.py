"""Generated C equals CasADi on 1,000 seeded random inputs per function, double and single precision."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import random_inputs, record

N = 1000
TOL = {"double": 1e-12, "single": 1e-4}
_ERRS: dict[str, dict[str, float]] = {"double": {}, "single": {}}


def draw(sixtrack, name: str, meta: dict, rng: np.random.Generator) -> dict[str, np.ndarray]:
    if name == "ctrl":
        ctrl = sixtrack.controllers[0]
        x = ctrl.sample(rng)
        x["rho_f"] = rng.uniform(-0.4, 0.4, 2)
        x["dtheta_f"] = rng.uniform(-0.2, 0.2, 6)
        return x
    if name in ("sigma_min_est", "dls_pinv"):  # Jacobians of real configurations
        js = sixtrack.function("jac_split")
        jt = np.array(js(rng.uniform(-np.pi, np.pi, 12), rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 2))[0])
        x = {"Jt": jt}
        if name == "dls_pinv":
            x |= {"eps": rng.uniform(0.01, 0.6), "lambda_max": rng.uniform(0.01, 0.3)}
        return x
    return random_inputs(meta, rng)


def rel_err(c: np.ndarray, ref: np.ndarray) -> float:
    """Norm-wise relative error ||c - ref||_inf / max(||ref||_inf, 1e-300)."""
    return float(np.max(np.abs(c - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


@pytest.mark.parametrize("precision", ["double", "single"])
def test_generated_c_equals_casadi(sixtrack, lib_double, lib_single, precision):
    lib = lib_double if precision == "double" else lib_single
    rng = np.random.default_rng(7)
    for name, meta in lib.manifest["functions"].items():
        fn, cfn = sixtrack.function(name), lib.functions[name]
        worst = 0.0
        for _ in range(N):
            x = draw(sixtrack, name, meta, rng)
            got = cfn(**x)
            ref = fn(**{k: np.reshape(v, fn.size_in(fn.index_in(k))) if np.ndim(v) > 0 else v for k, v in x.items()})
            for o in meta["outputs"]:  # both row-major once raveled (loader rows, numpy C order)
                worst = max(worst, rel_err(np.ravel(got[o["name"]]), np.array(ref[o["name"]]).ravel()))
        _ERRS[precision][name] = worst
        assert worst <= TOL[precision], f"{name} ({precision}): max relative error {worst:.3e}"
    record(f"c_vs_casadi_{precision}", {"inputs_per_function": N, "max_rel_err": _ERRS[precision]})
