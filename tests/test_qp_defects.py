"""The QP solver on problems made to break it: one test per way it once answered wrongly (D1-D7),
each with the status the contract documents and, where the problem has a solution, that solution.
Every status a solve returns must be one the contract declares."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from base.contract import QP_STATUSES
from base.paths import runtime_c_dir
from bench.qp_kkt import kkt
from runtime.qp import QPSolver, build_solver, write_contract

daqp = pytest.importorskip("daqp")
DECLARED = {s.value for s in QP_STATUSES}
NO = 1e30  # an absent bound


@pytest.fixture(scope="module")
def qp(tmp_path_factory) -> QPSolver:
    return QPSolver(build_solver(tmp_path_factory.mktemp("qp")))


def solve(qp: QPSolver, H, g, A, lo, hi, warm: bool = False):
    status, x, _ = qp.solve(H, g, np.atleast_2d(A), np.atleast_1d(lo), np.atleast_1d(hi), warm=warm)
    assert status in DECLARED, f"undeclared status {status}"
    return status, x


def daqp_x(H, g, A, lo, hi) -> np.ndarray:
    sense = np.where(lo == hi, 5, 0).astype(np.int32)
    x, _, flag, _ = daqp.solve(H, g, A, np.minimum(hi, 1e30), np.maximum(lo, -1e30), sense)
    assert flag == 1
    return x


def violation(A, lo, hi, x) -> float:
    """The largest miss of a bound, relative to |a_i|_1 |x|_inf and the bound."""
    ax = A @ x
    scale = np.abs(A).sum(axis=1) * np.abs(x).max() + np.maximum(
        np.where(lo > -1e20, abs(lo), 0), np.where(hi < 1e20, abs(hi), 0)
    )
    miss = np.maximum(np.where(lo > -1e20, lo - ax, 0), np.where(hi < 1e20, ax - hi, 0))
    return float(np.max(miss / np.maximum(scale, 1e-300), initial=0.0))


def spd(rng, n, cond):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (Q * np.logspace(0, np.log10(cond), n)) @ Q.T


def test_d1_a_warm_row_that_becomes_tiny_keeps_its_place(qp):
    """D1: the warm start's row whose image under H^-1/2 shrinks below any absolute threshold is a
    row still: no internal value escapes, and the answer is DAQP's."""
    rng = np.random.default_rng(1)
    H = spd(rng, 6, 10)
    g = rng.normal(size=6)
    A = rng.normal(size=(4, 6))
    x0 = np.linalg.solve(H, -g)
    lo, hi = np.full(4, -NO), A @ x0 - 0.5  # every row binds
    status, _ = solve(qp, H, g, A, lo, hi)
    assert status == qp.OK
    for scale in (1e-13, 1e-20, 1e-150):
        A2, hi2 = A.copy(), hi.copy()
        A2[0] *= scale
        hi2[0] *= scale
        status, x = solve(qp, H, g, A2, lo, hi2, warm=True)
        assert status == qp.OK, scale
        np.testing.assert_allclose(x, daqp_x(H, g, A, lo, hi), atol=1e-9)


def test_d2_builds_under_the_default_dialects(tmp_path):
    """D2: no name of the solver's clashes with the C library's under GCC's and Clang's defaults."""
    inc = write_contract(tmp_path)
    src = runtime_c_dir() / "shared" / "rg_qp.c"
    compilers = [c for c in ("gcc", "clang") if shutil.which(c)]
    assert compilers
    for cc in compilers:
        for std in ([], ["-std=gnu99"], ["-std=gnu11"], ["-std=gnu17"], ["-std=c99"], ["-std=c11"]):
            for prec in ([], ["-DROUGHGEN_SINGLE"]):
                cmd = [cc, *std, *prec, "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", f"-I{inc}"]
                r = subprocess.run([*cmd, str(src), "-o", str(tmp_path / "q.so")], capture_output=True, text=True)
                assert r.returncode == 0, (cmd, r.stderr)


def test_d3_every_variable_fixed_is_still_checked(qp):
    """D3: with every variable fixed by its own equality, bad data are refused as with any other."""
    H, g = np.diag([2.0, 3.0]), np.array([1.0, -1.0])
    A, b = np.array([[2.0, 0.0], [0.0, 4.0]]), np.array([1.0, 2.0])
    status, x = solve(qp, H, g, A, b, b)
    assert status == qp.OK
    np.testing.assert_array_equal(x, [0.5, 0.5])
    for bad in ("H", "g", "A", "lo"):
        args = {"H": H.copy(), "g": g.copy(), "A": A.copy(), "lo": b.copy()}
        args[bad].flat[0] = np.nan
        hi = args["lo"] if bad == "lo" else b
        assert solve(qp, args["H"], args["g"], args["A"], args["lo"], hi)[0] == qp.NOT_FINITE, bad
    tiny = np.array([[1e-310, 0.0], [0.0, 4.0]])  # x = 1 / 1e-310 is not a double
    assert solve(qp, H, g, tiny, b, b)[0] == qp.NOT_FINITE
    assert solve(qp, -H, g, A, b, b)[0] == qp.NOT_CONVEX
    A3 = np.vstack([A, [1.0, 1.0]])  # a third row that the fixed point misses
    assert solve(qp, H, g, A3, [*b, 2.0], [*b, NO])[0] == qp.INFEASIBLE
    assert solve(qp, H, g, A3, [*b, 0.5], [*b, NO])[0] == qp.OK


@pytest.mark.parametrize("shift", [1e18, 1e21, 1e25])
def test_d4_bounds_are_absent_only_when_given_absent(qp, shift):
    """D4: a finite bound stays a bound however far a.H^-1 g moves it, and its digits survive."""
    H, A = np.eye(3), np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    g = np.array([-shift, 1.0, -1.0])  # the unconstrained minimum is at x0 = shift
    lo, hi = np.array([-NO, -NO, -NO]), np.array([1.0, 2.0, -0.5])
    status, x = solve(qp, H, g, A, lo, hi)
    assert status == qp.OK
    assert abs(x[0] - 1.0) <= 1e-12 and violation(A, lo, hi, x) <= 1e-12
    np.testing.assert_allclose(x[1:], [-1.25, 0.75], atol=1e-12)
    status, _ = solve(qp, H, g, A, np.array([2.0, -NO, -NO]), hi)  # x0 >= 2 and x0 <= 1
    assert status == qp.INFEASIBLE
    status, _ = solve(qp, H, -g, A, np.array([2.0, -NO, -NO]), np.array([NO, 1.0, NO]))
    assert status == qp.INFEASIBLE


def test_d4_a_far_off_minimum_among_many_rows_is_solved_or_declined(qp):
    """D4 at large: random rows around a point and an unconstrained minimum 1e15-1e25 away. With an
    ordinary H every answer meets its rows; with H scaled by 1e-30 (the minimum 1e55 away) the digits
    the solve needs are gone, and it says NUMERICAL rather than running out of iterations or
    answering wrongly."""
    rng = np.random.default_rng(9)
    said = {}
    for t in range(60):
        n, m = 8, 14
        B = rng.normal(size=(n, n))
        H = (B @ B.T + 1e-3 * np.eye(n)) * (1e-30 if t % 2 else 1.0)
        A = rng.normal(size=(m, n))
        ax = A @ (0.3 * rng.normal(size=n))
        lo, hi = ax - rng.uniform(0, 1, m), ax + rng.uniform(0, 1, m)
        g = rng.normal(size=n) * 10.0 ** rng.uniform(15, 25)
        status, x = solve(qp, H, g, A, lo, hi)
        said.setdefault(t % 2, set()).add(status)
        if status == qp.OK:
            assert violation(A, lo, hi, x) <= 1e-9, t
    assert said[0] == {qp.OK}, said
    assert said[1] <= {qp.OK, qp.NUMERICAL}, said


def test_d5_tolerances_follow_the_problems_scale(qp):
    """D5: ill-conditioned and tiny or huge H solve to their own precision; consistent redundant
    equalities and a degenerate vertex are not called infeasible."""
    rng = np.random.default_rng(5)
    n, m = 12, 20
    A = rng.normal(size=(m, n))
    lo, hi = np.full(m, -NO), A @ (0.1 * rng.normal(size=n)) + rng.uniform(0.0, 0.1, m)
    for cond, scale in ((1e10, 1.0), (1e14, 1.0), (1e4, 1e-12), (1e4, 1e12)):
        H = spd(rng, n, cond) * scale
        g = rng.normal(size=n) * scale
        status, x = solve(qp, H, g, A, lo, hi)
        assert status == qp.OK, (cond, scale, status)
        assert violation(A, lo, hi, x) <= 1e-9, (cond, scale)
        assert kkt(H, g, A, lo, hi, x).dual <= 1e-9, (cond, scale)  # DAQP fails the cond 1e14 one
    H, g = spd(rng, n, 10) * 1e6, rng.normal(size=n) * 1e6
    E = rng.normal(size=(3, n))
    b = E @ rng.normal(size=n) * 1e6
    Ar = np.vstack([E, 3 * E, E[0] + E[1], -E[2]])  # rank 3 in 8 equalities, all consistent
    br = np.concatenate([b, 3 * b, [b[0] + b[1]], [-b[2]]])
    status, x = solve(qp, H, g, Ar, br, br)
    assert status == qp.OK
    np.testing.assert_allclose(x, daqp_x(H, g, E, b, b), rtol=1e-8, atol=1e-8 * np.abs(x).max())
    n, m = 34, 82  # a vertex where 82 rows meet, and the cost pulls through it
    x0 = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    H = spd(rng, n, 100)
    g = -H @ x0 - A.T @ rng.uniform(0.1, 1.0, m)  # so x0 is optimal with every row active
    lo, hi = np.full(m, -NO), A @ x0
    status, x = solve(qp, H, g, A, lo, hi)
    assert status == qp.OK
    np.testing.assert_allclose(x, x0, atol=1e-8)


def test_d6_a_singular_h_is_not_convex_at_any_diagonal_scale(qp, tmp_path):
    """D6: a singular H is NOT_CONVEX (not INFEASIBLE) however its rows and columns are scaled, and
    with the proximal option the same problems are solved."""
    rng = np.random.default_rng(6)
    B = rng.normal(size=(6, 4))
    H0 = B @ B.T  # rank 4 of 6
    A = rng.normal(size=(5, 6))
    lo, hi = -np.ones(5), np.ones(5)
    g = rng.normal(size=6)
    for span in (1e-5, 1e-2, 1.0, 1e2, 1e5):
        D = np.diag(np.logspace(-np.log10(span), np.log10(span), 6)) if span != 1.0 else np.eye(6)
        status, _ = solve(qp, D @ H0 @ D, g, A, lo, hi)
        assert status == qp.NOT_CONVEX, span
    prox = QPSolver(build_solver(tmp_path))
    prox.set_proximal(1e-6)
    Bb = np.vstack([A, np.eye(6)])  # bounded, so the semidefinite problem has a minimum
    lob, hib = np.concatenate([lo, -np.ones(6)]), np.concatenate([hi, np.ones(6)])
    status, x = prox.solve(H0, g, Bb, lob, hib, warm=False)[:2]
    assert status == prox.OK
    assert kkt(H0, g, Bb, lob, hib, x).holds(1e-9)


def test_d7_rows_small_in_the_hessians_metric_are_kept(qp):
    """D7: a row whose image under L^-1 is 1e-13 long is a row like any other: the answer meets it."""
    H, g = np.diag([1e12, 1e12, 1.0]), np.array([0.0, 0.0, -1.0])
    tiny = np.array([[1e-7, 1e-7, 0.0]])
    status, x = solve(qp, H, g, tiny, [1.0], [1.0])
    assert status == qp.OK
    np.testing.assert_allclose(x, [5e6, 5e6, 1.0], rtol=1e-10)
    status, x = solve(qp, H, g, tiny, [1.0], [NO])  # an inequality, found violated
    assert status == qp.OK
    np.testing.assert_allclose(x, [5e6, 5e6, 1.0], rtol=1e-10)
    status, x = solve(qp, H, g, tiny, [-1.0], [1.0])  # slack
    assert status == qp.OK
    np.testing.assert_allclose(x, [0.0, 0.0, 1.0], atol=1e-12)
    status, _ = solve(qp, H, g, np.vstack([tiny, tiny]), [1.0, -NO], [NO, 0.5])
    assert status == qp.INFEASIBLE


def test_every_status_is_declared_on_random_bad_problems(qp):
    """Random mixtures of the above: whatever comes back is declared, an OK answer meets its rows, and
    INFEASIBLE is said only where a linear program finds no feasible point either."""
    rng = np.random.default_rng(0)
    claimed: dict[int, int] = {}
    for trial in range(300):
        n, m = int(rng.integers(1, 12)), int(rng.integers(0, 16))
        B = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-6, 6, n)
        H = B @ B.T if trial % 3 else B @ np.diag(rng.integers(0, 2, n)) @ B.T
        g = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8)
        A = rng.normal(size=(m, n)) * 10.0 ** rng.uniform(-8, 8, (m, 1))
        A[rng.random((m, n)) < 0.3] = 0
        c = A @ rng.normal(size=n)
        lo, hi = c - rng.uniform(0, 1, m), c + rng.uniform(0, 1, m)
        shifted = rng.random(m) < 0.15  # rows moved off the point: some problems become infeasible
        lo[shifted] += rng.uniform(0, 2, shifted.sum())
        hi = np.maximum(hi, lo - (rng.random(m) < 0.05))  # and a few with crossed bounds
        lo[rng.random(m) < 0.3] = -NO
        eq = rng.random(m) < 0.2
        lo[eq] = hi[eq]
        status, x = solve(qp, H, g, A, lo, hi, warm=bool(trial % 2))
        if status == qp.OK:
            assert violation(A, lo, hi, x) <= 1e-7, trial
        if status == qp.INFEASIBLE:  # no point meets the rows: an LP finds none either
            assert not feasible(A, lo, hi), trial
        claimed[status] = claimed.get(status, 0) + 1
    assert claimed.get(qp.INFEASIBLE, 0) >= 20 and claimed.get(qp.OK, 0) >= 30, claimed


def feasible(A, lo, hi) -> bool:
    """Whether some x meets lo <= Ax <= hi to 1e-9 (relative), by linear programming."""
    from scipy.optimize import linprog

    if np.any(lo > hi):
        return False
    scale = np.maximum(np.abs(A).sum(axis=1), 1e-300)
    with np.errstate(over="ignore"):  # a huge bound over a tiny row is +-inf: absent or unmeetable alike
        An, lon, hin = A / scale[:, None], lo / scale, hi / scale  # rows of unit 1-norm
    up, down = hi < 1e20, lo > -1e20
    r = linprog(np.zeros(A.shape[1]), A_ub=np.vstack([An[up], -An[down]]), b_ub=np.concatenate([hin[up], -lon[down]]),
                bounds=(None, None), method="highs")  # fmt: skip
    if r.status != 0:
        return False
    return violation(A, lo, hi, r.x) <= 1e-7


@pytest.mark.parametrize("precision", ["double", "single"])
def test_sanitizer_fuzz_of_the_solver(tmp_path, precision):
    """The solver alone under ASan and UBSan: hostile problems of every kind, cold and warm, proximal on
    and off; every status declared, x untouched unless OK, every OK answer meeting its rows."""
    from codegen.targets.host.fuzz import qp_fuzz

    summary = qp_fuzz(tmp_path, iterations=6000, seed=7, precision=precision)
    solves = int(summary.split()[0])
    assert solves >= 6000, summary
    assert "status 0 " in summary and "status 1 " in summary, summary
