"""The embedded QP solver (``runtime/c/shared/rg_qp.c``) against DAQP and its own KKT conditions."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from base.contract import QP_PARTS
from codegen.targets import host
from runtime.qp import QPSolver, build_solver, write_contract

daqp = pytest.importorskip("daqp")


@pytest.fixture(scope="module", params=["double", "single"])
def solver(request, tmp_path_factory) -> QPSolver:
    return QPSolver(build_solver(tmp_path_factory.mktemp("qp"), request.param), request.param)


def random_qp(rng: np.random.Generator, n: int = 50, m_eq: int = 6, m_in: int = 44):
    """A strictly convex QP whose constraints hold at a known point (so it is feasible)."""
    B = rng.normal(size=(n, n))
    H = B @ B.T / n + 0.1 * np.eye(n)
    g = rng.normal(size=n) * 3
    A = rng.normal(size=(m_eq + m_in, n))
    x0 = rng.normal(size=n) * 0.1
    ax = A @ x0
    lo = ax - rng.uniform(0.01, 0.5, m_eq + m_in)
    hi = ax + rng.uniform(0.01, 0.5, m_eq + m_in)
    lo[:m_eq] = hi[:m_eq] = ax[:m_eq]
    one_sided = rng.random(m_eq + m_in) < 0.3
    one_sided[:m_eq] = False
    lo[one_sided] = -1e30
    return H, g, A, lo, hi


def reference(H, g, A, lo, hi) -> np.ndarray:
    sense = np.where(lo == hi, 5, 0).astype(np.int32)  # 5: equality
    x, _, flag, _ = daqp.solve(H, g, A, hi, np.maximum(lo, -1e30), sense)
    assert flag == 1
    return x


@pytest.mark.parametrize("seed", range(12))
def test_equals_daqp(solver, seed):
    rng = np.random.default_rng(seed)
    H, g, A, lo, hi = random_qp(rng)
    status, x, _ = solver.solve(H, g, A, lo, hi)
    assert status == 0
    ref = reference(H, g, A, lo, hi)
    tol = 1e-8 if solver.precision == "double" else 2e-3
    assert np.max(np.abs(x - ref)) <= tol * max(1.0, np.max(np.abs(ref)))
    ax = A @ x
    slack = 1e-8 if solver.precision == "double" else 1e-3
    assert np.all(ax >= lo - slack) and np.all(ax <= hi + slack)


def test_kkt_on_degenerate_problem(solver):
    """Duplicated rows (so that active rows become linearly dependent) and bounds active at once."""
    rng = np.random.default_rng(99)
    H, g, A, lo, hi = random_qp(rng, n=20, m_eq=2, m_in=10)
    A = np.vstack([A, A[2:8], 2 * A[2:8]])
    lo = np.concatenate([lo, lo[2:8], 2 * lo[2:8]])
    hi = np.concatenate([hi, hi[2:8], 2 * hi[2:8]])
    status, x, _ = solver.solve(H, g, A, lo, hi)
    assert status == 0
    tol = 1e-7 if solver.precision == "double" else 2e-3
    np.testing.assert_allclose(x, reference(H, g, A, lo, hi), atol=tol)


def test_warm_start_reuses_the_active_set(solver):
    rng = np.random.default_rng(5)
    H, g, A, lo, hi = random_qp(rng)
    status, _, cold = solver.solve(H, g, A, lo, hi, warm=False)
    assert status == 0
    g2 = g + 1e-3 * rng.normal(size=g.size)  # the next tick: nearly the same problem
    status, x2, warm = solver.solve(H, g2, A, lo, hi, warm=True)
    assert status == 0 and solver.warm_used()
    assert warm < cold / 3
    tol = 1e-8 if solver.precision == "double" else 2e-3
    np.testing.assert_allclose(x2, reference(H, g2, A, lo, hi), atol=tol)


def test_fixed_variables_are_eliminated(solver):
    """Rows with one non-zero and equal bounds (a foot's forces held at zero) fix their variable; the
    rest is solved as before, and the warm start survives a change of which variables are fixed."""
    rng = np.random.default_rng(7)
    H, g, A, lo, hi = random_qp(rng, n=30, m_eq=2, m_in=10)
    tol = 1e-9 if solver.precision == "double" else 2e-4
    for trial in range(3):
        idx = rng.choice(30, 8, replace=False)
        fix = np.zeros((8, 30))
        fix[np.arange(8), idx] = rng.uniform(0.5, 2, 8)
        val = rng.normal(size=8) * 0.05
        A2, lo2, hi2 = np.vstack([A, fix]), np.concatenate([lo, val]), np.concatenate([hi, val])
        status, x, _ = solver.solve(H, g, A2, lo2, hi2, warm=trial > 0)
        assert status == 0
        np.testing.assert_allclose(x[idx] * fix[np.arange(8), idx], val, atol=tol)
        np.testing.assert_allclose(x, reference(H, g, A2, lo2, hi2), atol=tol)


def test_statuses(solver):
    rng = np.random.default_rng(3)
    H, g, A, lo, hi = random_qp(rng, n=10, m_eq=1, m_in=5)
    x_before = np.full(10, 7.0)
    # infeasible: two equalities on the same row with different values
    A2 = np.vstack([A, A[0]])
    lo2, hi2 = np.append(lo, lo[0] + 1), np.append(hi, hi[0] + 1)
    status, x, _ = solver.solve(H, g, A2, lo2, hi2, x_init=x_before)
    assert status == solver.INFEASIBLE and np.all(x == 7.0)  # output untouched
    status, *_ = solver.solve(-H, g, A, lo, hi)
    assert status == solver.NOT_CONVEX
    g_nan = g.copy()
    g_nan[3] = np.nan
    status, *_ = solver.solve(H, g_nan, A, lo, hi)
    assert status == solver.NOT_FINITE
    status, *_ = solver.solve(np.eye(70), np.zeros(70), np.zeros((0, 70)), np.zeros(0), np.zeros(0))
    assert status == solver.BAD_SIZE
    lo_bad = lo.copy()
    lo_bad[2] = hi[2] + 1
    status, *_ = solver.solve(H, g, A, lo_bad, hi)
    assert status == solver.INFEASIBLE


def test_unconstrained_and_zero_rows(solver):
    rng = np.random.default_rng(8)
    H, g, *_ = random_qp(rng, n=8, m_eq=0, m_in=1)
    A = np.zeros((2, 8))
    status, x, _ = solver.solve(H, g, A, np.array([-1.0, 0.0]), np.array([1.0, 0.0]))
    assert status == 0
    tol = 1e-10 if solver.precision == "double" else 1e-4
    np.testing.assert_allclose(x, np.linalg.solve(H, -g), atol=tol * max(1, np.abs(x).max()))


def test_compiles_strict_for_cortex_m4(tmp_path):
    cc = "arm-none-eabi-gcc"
    from shutil import which

    if which(cc) is None:
        pytest.skip("arm-none-eabi-gcc not installed")
    from codegen.targets import cortex_m4

    src = Path(__file__).resolve().parents[1] / "runtime" / "c" / "shared" / "rg_qp.c"
    inc = f"-I{write_contract(tmp_path)}"
    for flags in ([], ["-DROUGHGEN_SINGLE"]):
        subprocess.run([cc, *cortex_m4.CFLAGS, *flags, inc, "-c", str(src), "-o", str(tmp_path / "qp.o")], check=True)


def test_parts_are_timed_only_with_a_clock(tmp_path):
    """Without RG_QP_CLOCK every part reads 0; with one (here a counter that ticks once per read) a cold
    solve passes through every part, and the parts add up to the reads the solve made."""
    PARTS = [name.lower() for name, _ in QP_PARTS]
    H, g, A, lo, hi = random_qp(np.random.default_rng(5))
    plain = QPSolver(build_solver(tmp_path / "plain"))
    prep = plain.prepare(H, g, A, lo, hi)
    assert plain.solve_prepared(prep, warm=False) == plain.OK
    assert plain.part_cycles() == dict.fromkeys(PARTS, 0)

    out = tmp_path / "clocked"
    lib = build_solver(out)
    clock = out / "clock.c"
    clock.write_text(
        "#include <stdint.h>\nuint32_t reads;\nuint32_t test_clock(void);\n"
        "uint32_t test_clock(void) { return ++reads; }\n"
    )
    src = Path(__file__).resolve().parents[1] / "runtime" / "c" / "shared" / "rg_qp.c"
    subprocess.run(
        [
            host.CC,
            *host.CFLAGS,
            "-DRG_QP_CLOCK=test_clock",
            f"-I{out}",
            str(src),
            str(clock),
            "-o",
            str(lib),
            *host.LDFLAGS,
        ],
        check=True,
    )
    timed = QPSolver(lib)
    reads = ctypes.c_uint32.in_dll(timed._lib, "reads")
    prep = timed.prepare(H, g, A, lo, hi)
    before = reads.value
    assert timed.solve_prepared(prep, warm=False) == timed.OK
    parts = timed.part_cycles()
    assert all(parts[p] > 0 for p in PARTS), parts
    assert sum(parts.values()) == reads.value - before - 1  # the first read starts the solve's clock
    np.testing.assert_allclose(prep.x, reference(H, g, A, lo, hi), atol=1e-8)
