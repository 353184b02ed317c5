"""sigma_min estimate vs numpy's SVD and the DLS inverse vs numpy's formula, on real and near-singular Jacobians."""

from __future__ import annotations

import numpy as np

from models.sixtrack.params import load_params
from tests.conftest import assert_close, record

P = load_params()


def jacobians(sixtrack, rng, n: int, near_singular: bool, depth: tuple[float, float] = (-3, -1)):
    js = sixtrack.function("jac_split")
    for _ in range(n):
        theta = rng.uniform(-np.pi, np.pi, 12)
        if near_singular:  # every track vertical: forward motion is reproducible by the flippers
            theta[1::2] = np.pi / 2 - P.delta - theta[0::2] + rng.normal(0, 10 ** rng.uniform(*depth), 6)
        yield np.array(js(theta, rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 2))[0])


def test_sigma_min_matches_svd(sixtrack):
    f = sixtrack.function("sigma_min_est")
    rng = np.random.default_rng(11)
    worst = {}
    for label, near in (("random", False), ("near_singular", True)):
        errs, smallest = [], np.inf
        for jt in jacobians(sixtrack, rng, 300, near):
            ref = np.linalg.svd(jt, compute_uv=False)[-1]
            smallest = min(smallest, ref)
            errs.append(abs(float(f(jt)) - ref) / ref)
        worst[label] = {"max_rel_err": max(errs), "smallest_sigma": smallest}
        assert max(errs) <= 1e-6, f"{label}: {max(errs):.2e}"
    assert worst["near_singular"]["smallest_sigma"] < 1e-3  # the set really reaches the singular region
    # Deeper than that the Gram matrix limits the estimate to absolute accuracy (~1e-16 kappa^2 relative).
    abs_errs = [
        abs(float(f(jt)) - np.linalg.svd(jt, compute_uv=False)[-1])
        for jt in jacobians(sixtrack, rng, 100, True, depth=(-7, -3))
    ]
    worst["deep_singular_max_abs_err"] = max(abs_errs)
    assert max(abs_errs) <= 1e-7  # ~sqrt(machine eps) * sigma_max, far below the damping threshold eps
    # Exactly singular: the estimate is zero to round-off.
    jt = next(jacobians(sixtrack, rng, 1, False))
    jt[:, 1] = jt[:, 0]
    assert float(f(jt)) < 1e-7
    record("sigma_min_vs_svd", worst)


def test_dls_inverse_equals_numpy_formula(sixtrack):
    f = sixtrack.function("dls_pinv")
    rng = np.random.default_rng(12)
    lam = P.lambda_max
    branches = set()
    for near in (False, True):
        for jt in jacobians(sixtrack, rng, 100, near):
            eps = 0.3 if not near else 0.05
            s = np.linalg.svd(jt, compute_uv=False)[-1]
            eta2 = 0.0 if s >= eps else (1 - (s / eps) ** 2) * lam**2
            branches.add(eta2 > 0)
            ref = jt.T @ np.linalg.inv(jt @ jt.T + eta2 * np.eye(18)) if eta2 > 0 else np.linalg.pinv(jt)
            got = np.array(f(jt, eps, lam))
            scale = np.abs(ref).max()
            assert_close(got / scale, ref / scale, atol=1e-8, what=f"DLS inverse (eta2={eta2:.3g}, sigma={s:.3g})")
    assert branches == {True, False}
