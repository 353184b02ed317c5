"""The QP solver on the public Maros-Meszaros problems with n <= 200 (``bench/data``), judged by the
KKT referee from each answer alone: it solves every problem DAQP solves, and never says it solved
one it did not. Its rows reordered and rescaled change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from base.contract import QP_INF
from bench import qp as bench_qp
from bench.qp_kkt import kkt
from runtime.qp import QPSolver, build_solver

daqp = pytest.importorskip("daqp")


@pytest.fixture(scope="module")
def solver(tmp_path_factory) -> QPSolver:
    s = QPSolver(build_solver(tmp_path_factory.mktemp("mm"), max_n=bench_qp.MAX_N, max_m=bench_qp.MAX_M))
    s.set_proximal(bench_qp.PROX)
    assert s.limits["RG_QP_MAX_M"] == bench_qp.MAX_M
    return s


@pytest.fixture(scope="module")
def problems() -> list[bench_qp.Problem]:
    found = bench_qp.problems()
    assert len(found) == 36 and all(p.n <= 200 for p in found)
    return found


def grade(p: bench_qp.Problem, x) -> bool:
    return kkt(p.H, p.g, p.A, np.maximum(p.lo, -QP_INF), np.minimum(p.hi, QP_INF), x).holds(bench_qp.TOL)


def test_solves_every_problem_daqp_solves_and_none_wrongly(solver, problems):
    solve = bench_qp._rg_qp(solver)
    missed, wrong = [], []
    for p in problems:
        said, x = solve(p)
        if said and not grade(p, x):
            wrong.append(p.name)
        d_said, d_x = bench_qp._daqp(p)
        if d_said and grade(p, d_x) and not said:
            missed.append(p.name)
    assert not wrong, f"said solved, fails the referee: {wrong}"
    assert not missed, f"DAQP solves, rg_qp does not: {missed}"


def test_row_order_and_scale_do_not_matter(solver, problems):
    rng = np.random.default_rng(1)
    for p in problems:
        perm = rng.permutation(p.A.shape[0])
        scale = 2.0 ** rng.integers(-3, 4, p.A.shape[0]) * rng.uniform(0.5, 1.5, p.A.shape[0])
        q = bench_qp.Problem(p.name, p.H, p.g, p.A[perm] * scale[:, None], p.lo[perm] * scale, p.hi[perm] * scale)
        said, x = bench_qp._rg_qp(solver)(q)
        assert said and grade(q, x), p.name


def test_the_referee_refuses_what_is_wrong(problems):
    """The judge itself: DAQP's answers pass it; the same answers nudged off their active set fail."""
    p = next(q for q in problems if q.name == "HS21")
    _, x = bench_qp._daqp(p)
    assert grade(p, x)
    assert not grade(p, x + 1e-3)  # off the bounds it held: infeasible or no longer stationary
    assert not grade(p, np.zeros_like(x))
