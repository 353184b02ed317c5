"""The embedded QP solver against its peers: the Maros-Meszaros problems with n <= 200 and random
dense QPs of the whole-body controller's size (``roughgen bench``'s ``qp`` section).

Every answer is judged by one referee, :func:`bench.qp_kkt.kkt`, from the point alone: a solver
that says it solved a problem and whose point fails the referee's tolerances is counted *wrong*.
All solvers run through their Python bindings in the same process and run, on the same dense
data, each at the settings that serve it best on this set (listed in the result's ``settings``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io as sio
import scipy.sparse as sp

from base import paths
from base.contract import QP_INF
from bench.qp_kkt import kkt, objective
from runtime.qp import QPSolver, build_solver

DATA = Path(__file__).resolve().parent / "data" / "maros_meszaros"
#: A solve is right when the referee's relative primal and dual residuals are both within this.
TOL = 1e-6
#: The limits rg_qp is built with here: room for every problem of the set (KSIP has 1001 rows).
MAX_N, MAX_M = 200, 1030
PROX = 1e-7
#: What a failed or wrong solve counts as in the shifted geometric mean, and its shift.
FAIL_S = 10.0
SHIFT_S = 1e-3
SETTINGS = {
    "rg_qp": f"cold; RG_QP_MAX_N {MAX_N}, RG_QP_MAX_M {MAX_M}; proximal option {PROX:g}",
    "daqp": "defaults (automatic proximal regularisation for singular H)",
    "piqp": "DenseSolver, eps_abs 1e-9, eps_rel 0",
    "proxsuite": "proxqp.dense, eps_abs 1e-9, eps_rel 0, max_iter 10000",
    "osqp": "eps_abs 1e-9, eps_rel 0, polishing, max_iter 100000",
    "quadprog": "Goldfarb-Idnani (needs a positive definite H)",
}


@dataclass(frozen=True)
class Problem:
    name: str
    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    lo: np.ndarray  #: -inf where absent
    hi: np.ndarray  #: +inf where absent

    @property
    def n(self) -> int:
        return self.g.size


def load(path: Path) -> Problem:
    """One problem of the set: ``P`` is read whole (symmetrised), bounds beyond 9e19 are absent."""
    d = sio.loadmat(str(path))
    P = sp.csc_matrix(d["P"]).astype(float).toarray()
    H = 0.5 * (P + P.T)
    A = sp.csc_matrix(d["A"]).astype(float).toarray()
    lo, hi = (np.asarray(d[k], dtype=float).ravel() for k in ("l", "u"))
    lo[lo < -9e19], hi[hi > 9e19] = -np.inf, np.inf
    return Problem(path.stem, H, np.asarray(d["q"], dtype=float).ravel(), A, lo, hi)


def problems(data: Path = DATA) -> list[Problem]:
    return [load(p) for p in sorted(data.glob("*.mat"))]


Solve = Callable[[Problem], "tuple[bool, np.ndarray | None]"]


def _rg_qp(solver: QPSolver) -> Solve:
    def solve(p: Problem) -> tuple[bool, np.ndarray | None]:
        lo, hi = np.maximum(p.lo, -1e30), np.minimum(p.hi, 1e30)
        status, x, _ = solver.solve(p.H, p.g, p.A, lo, hi, warm=False)
        ok = solver.statuses[status] == "ok"
        return ok, x if ok else None

    return solve


def _daqp(p: Problem) -> tuple[bool, np.ndarray | None]:
    import daqp

    sense = np.where(p.lo == p.hi, 5, 0).astype(np.int32)
    x, _, flag, _ = daqp.solve(p.H, p.g, p.A, np.minimum(p.hi, 1e30), np.maximum(p.lo, -1e30), sense)
    return flag in (1, 2), np.asarray(x)


def _split(p: Problem):
    """Equalities, two-sided inequalities and the variables' own bounds (the set's last n rows)."""
    n = p.n
    C, lo, hi = p.A[:-n], p.lo[:-n], p.hi[:-n]
    eq = lo == hi
    return C[eq], hi[eq], C[~eq], lo[~eq], hi[~eq], p.lo[-n:], p.hi[-n:]


def _piqp(p: Problem) -> tuple[bool, np.ndarray | None]:
    import piqp

    Ae, be, G, gl, gu, xl, xu = _split(p)
    s = piqp.DenseSolver()
    s.settings.eps_abs, s.settings.eps_rel, s.settings.verbose = 1e-9, 0.0, False
    f = np.asfortranarray
    s.setup(
        f(p.H),
        p.g,
        f(Ae) if len(Ae) else None,
        be if len(be) else None,
        f(G) if len(G) else None,
        gl if len(G) else None,
        gu if len(G) else None,
        xl,
        xu,
    )
    status = s.solve()
    return status == piqp.PIQP_SOLVED, np.array(s.result.x)


def _proxsuite(p: Problem) -> tuple[bool, np.ndarray | None]:
    import proxsuite

    Ae, be, G, gl, gu, xl, xu = _split(p)
    n = p.n
    C = np.vstack([G, np.eye(n)])
    lo, hi = np.concatenate([gl, xl]), np.concatenate([gu, xu])
    lo, hi = np.maximum(lo, -QP_INF), np.minimum(hi, QP_INF)
    r = proxsuite.proxqp.dense.solve(
        p.H,
        p.g,
        Ae if len(Ae) else None,
        be if len(be) else None,
        C,
        lo,
        hi,
        eps_abs=1e-9,
        eps_rel=0.0,
        max_iter=10000,
        verbose=False,
    )
    return r.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED, np.array(r.x)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """The C library's own prints (OSQP's polishing notes) kept off the bench's output."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def _osqp(p: Problem) -> tuple[bool, np.ndarray | None]:
    import osqp

    s = osqp.OSQP()
    lo, hi = np.maximum(p.lo, -1e30), np.minimum(p.hi, 1e30)
    s.setup(
        sp.triu(sp.csc_matrix(p.H), format="csc"),
        p.g,
        sp.csc_matrix(p.A),
        lo,
        hi,
        verbose=False,
        eps_abs=1e-9,
        eps_rel=0.0,
        polishing=True,
        max_iter=100000,
    )
    with _quiet():
        r = s.solve()
    return r.info.status_val in (1,), None if r.x is None else np.array(r.x)


def _quadprog(p: Problem) -> tuple[bool, np.ndarray | None]:
    import quadprog

    Ae, be, G, gl, gu, xl, xu = _split(p)
    n = p.n
    rows = [Ae]
    rhs = [be]
    for M, l, u in ((G, gl, gu), (np.eye(n), xl, xu)):
        fl, fu = np.isfinite(l), np.isfinite(u)
        rows += [M[fl], -M[fu]]
        rhs += [l[fl], -u[fu]]
    Cq, bq = np.vstack(rows), np.concatenate(rhs)
    try:
        x = quadprog.solve_qp(p.H, -p.g, Cq.T, bq, meq=len(Ae))[0]
    except ValueError:  # not positive definite, or infeasible
        return False, None
    return True, np.asarray(x)


def peers() -> dict[str, Solve]:
    """The peers whose Python package is installed, in the order they are reported."""
    import importlib.util

    found: dict[str, Solve] = {}
    for name, fn in (
        ("daqp", _daqp),
        ("piqp", _piqp),
        ("proxsuite", _proxsuite),
        ("osqp", _osqp),
        ("quadprog", _quadprog),
    ):
        if importlib.util.find_spec(name) is not None:
            found[name] = fn
    return found


def maros_meszaros(progress: Callable[[str], None], repeats: int = 3) -> dict[str, Any]:
    """Each solver on each problem: right, wrong (said solved, failed the referee) or failed, and its
    time (median of ``repeats`` solves)."""
    out_dir = paths.build_dir() / "bench" / "qp"
    out_dir.mkdir(parents=True, exist_ok=True)
    ours = QPSolver(build_solver(out_dir, max_n=MAX_N, max_m=MAX_M))
    ours.set_proximal(PROX)
    solvers: dict[str, Solve] = {"rg_qp": _rg_qp(ours), **peers()}
    rows: dict[str, dict[str, Any]] = {}
    probs = problems()
    for k, p in enumerate(probs, 1):
        row: dict[str, Any] = {"n": p.n, "m": int(p.A.shape[0])}
        for name, solve in solvers.items():
            times = []
            said, x = False, None
            for _ in range(repeats):
                t0 = time.perf_counter()
                said, x = solve(p)
                times.append(time.perf_counter() - t0)
            lo, hi = np.maximum(p.lo, -QP_INF), np.minimum(p.hi, QP_INF)
            grade = kkt(p.H, p.g, p.A, lo, hi, x) if x is not None else None
            good = grade is not None and grade.holds(TOL)
            row[name] = {
                "verdict": ("right" if good else "wrong") if said else "failed",
                "s": float(np.median(times)),
                "primal": None if grade is None else grade.primal,
                "dual": None if grade is None else grade.dual,
                "objective": None if x is None else objective(p.H, p.g, x),
            }
        rows[p.name] = row
        progress(
            f"bench: Maros-Meszaros {k}/{len(probs)} {p.name} (n {p.n}): "
            + " ".join(f"{s} {row[s]['verdict']}" for s in solvers)
        )
    summary = {}
    for name in solvers:
        verdicts = [r[name]["verdict"] for r in rows.values()]
        right = [r[name]["s"] for r in rows.values() if r[name]["verdict"] == "right"]
        summary[name] = {
            "right": verdicts.count("right"),
            "wrong": verdicts.count("wrong"),
            "failed": verdicts.count("failed"),
            "sgm_s": shifted_geomean(
                [r[name]["s"] if r[name]["verdict"] == "right" else FAIL_S for r in rows.values()]
            ),
            "median_right_s": float(np.median(right)) if right else None,
        }
    return {
        "problems": rows,
        "summary": summary,
        "settings": {k: SETTINGS[k] for k in solvers},
        "order": list(solvers),  # ours first, then the peers (the result's keys are written sorted)
        "tol": TOL,
    }


def shifted_geomean(seconds: list[float]) -> float:
    """exp(mean(log(t + shift))) - shift, the benchmark literature's time summary (shift 1 ms)."""
    return float(np.exp(np.mean(np.log(np.asarray(seconds) + SHIFT_S))) - SHIFT_S)


def random_qp(rng: np.random.Generator, n: int, m: int):
    """A strictly convex dense QP with a known feasible point, about a third of its rows one-sided."""
    B = rng.normal(size=(n, n))
    H = B @ B.T / n + 0.1 * np.eye(n)
    g = rng.normal(size=n) * 3
    A = rng.normal(size=(m, n))
    ax = A @ (rng.normal(size=n) * 0.1)
    lo, hi = ax - rng.uniform(0.01, 0.5, m), ax + rng.uniform(0.01, 0.5, m)
    lo[rng.random(m) < 0.3] = -1e30
    return H, g, A, lo, hi


def random_dense(
    progress: Callable[[str], None],
    n: int = 34,
    m: int = 80,
    cold: int = 200,
    repeats: int = 5,
    sequences: int = 20,
    ticks: int = 100,
    seed: int = 36,
) -> dict[str, Any]:
    """Cold solves of ``cold`` random problems, each ``repeats`` times with rg_qp and DAQP taking turns
    to go first (a problem's time: the median of its repeats), and warm solves along ``sequences``
    drifting sequences (g and the bounds move a little each tick, as a controller's do): same data."""
    import daqp

    rng = np.random.default_rng(seed)
    ours = QPSolver(build_solver(paths.build_dir() / "bench" / "qp"))
    t: dict[str, list[float]] = {"rg_qp_cold": [], "daqp_cold": [], "rg_qp_warm": [], "daqp_warm": []}
    ratios = []
    worst = 0.0

    def daqp_solve(H, g, A, lo, hi, sense):
        t0 = time.perf_counter_ns()
        x, _, flag, info = daqp.solve(H, g, A, hi, lo, sense)
        return (time.perf_counter_ns() - t0) / 1e3, np.asarray(x), flag, info

    def ours_cold(prep) -> tuple[float, int]:
        t0 = time.perf_counter_ns()
        status = ours.solve_prepared(prep, warm=False)
        return (time.perf_counter_ns() - t0) / 1e3, status

    for _ in range(cold):
        H, g, A, lo, hi = random_qp(rng, n, m)
        prep = ours.prepare(H, g, A, lo, hi)
        sense = np.zeros(m, dtype=np.int32)
        mine, theirs = [], []
        for r in range(repeats):
            if r % 2 == 0:
                us, status = ours_cold(prep)
                us_d, ref, flag, _ = daqp_solve(H, g, A, lo, hi, sense)
            else:
                us_d, ref, flag, _ = daqp_solve(H, g, A, lo, hi, sense)
                us, status = ours_cold(prep)
            if status != 0 or flag != 1:
                raise RuntimeError(f"random dense QP: rg_qp status {status}, DAQP flag {flag}")
            mine.append(us)
            theirs.append(us_d)
        t["rg_qp_cold"].append(float(np.median(mine)))
        t["daqp_cold"].append(float(np.median(theirs)))
        ratios.append(t["rg_qp_cold"][-1] / t["daqp_cold"][-1])
        worst = max(worst, float(np.max(np.abs(prep.x - ref))))
    for _ in range(sequences):
        H, g, A, lo, hi = random_qp(rng, n, m)
        sense = np.zeros(m, dtype=np.int32)
        ours.reset()
        for k in range(ticks):
            g = g + 0.05 * rng.normal(size=n)
            shift = 0.01 * rng.normal(size=m)
            lo, hi = np.where(lo > -QP_INF, lo + shift, lo), hi + shift
            prep = ours.prepare(H, g, A, lo, hi)
            t0 = time.perf_counter_ns()
            status = ours.solve_prepared(prep, warm=True)
            us_ours = (time.perf_counter_ns() - t0) / 1e3
            us, ref, flag, info = daqp_solve(H, g, A, lo, hi, sense)
            if status != 0 or flag != 1:
                raise RuntimeError(f"drifting QP: rg_qp status {status}, DAQP flag {flag}")
            lam = np.asarray(info["lam"])  # DAQP's warm start: 1 active at the upper bound, 3 at the lower
            sense = np.where(lam > 0, 1, np.where(lam < 0, 3, 0)).astype(np.int32)
            if k > 0:  # the first tick of a sequence is cold for both
                t["rg_qp_warm"].append(us_ours)
                t["daqp_warm"].append(us)
            worst = max(worst, float(np.max(np.abs(prep.x - ref))))
    stats = {k: {"us_median": float(np.median(v)), "us_p99": float(np.percentile(v, 99))} for k, v in t.items()}
    ratio = {q: float(np.percentile(ratios, p)) for q, p in (("p10", 10), ("median", 50), ("p90", 90))}
    out = {
        "n": n,
        "m": m,
        "cold_problems": cold,
        "cold_repeats": repeats,
        "cold_ratio": ratio,
        "sequences": sequences,
        "ticks": ticks,
        **stats,
        "max_abs_x_diff": worst,
    }
    progress(
        f"bench: random dense QPs n {n} m {m}: cold rg_qp {stats['rg_qp_cold']['us_median']:.1f} us, "
        f"DAQP {stats['daqp_cold']['us_median']:.1f} us (per problem rg_qp / DAQP {ratio['median']:.2f}, "
        f"p10 {ratio['p10']:.2f}, p90 {ratio['p90']:.2f}); "
        f"warm p99 rg_qp {stats['rg_qp_warm']['us_p99']:.1f} us, DAQP {stats['daqp_warm']['us_p99']:.1f} us"
    )
    return out


def run(progress: Callable[[str], None], quick: bool = False) -> dict[str, Any]:
    return {
        "maros_meszaros": maros_meszaros(progress, repeats=1 if quick else 3),
        "random_dense": random_dense(progress, sequences=5 if quick else 20),
    }


def markdown(bench: dict) -> list[str]:
    q = bench.get("qp")
    if not q:
        return []
    mm, rd = q["maros_meszaros"], q["random_dense"]
    solvers = mm.get("order") or list(mm["summary"])
    n_probs = len(mm["problems"])
    lines = [
        f"### The QP solver on Maros-Meszaros (the {n_probs} problems with n <= 200)",
        "",
        f"Every answer judged by one KKT referee from the point alone (relative primal and dual residuals "
        f"<= {mm['tol']:g}); *wrong*: said solved and failed the referee (its larger residual in brackets); "
        "-: said it failed. Same run, Python bindings, dense data.",
        "",
        "| solver | right | wrong | failed | shifted geomean [ms] | median of right [ms] | settings |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in solvers:
        s = mm["summary"][name]
        med = f"{s['median_right_s'] * 1e3:.2f}" if s["median_right_s"] is not None else "-"
        lines.append(
            f"| {name} | {s['right']} | {s['wrong']} | {s['failed']} | {s['sgm_s'] * 1e3:.2f} | {med} "
            f"| {mm['settings'][name]} |"
        )

    def mark(v: dict) -> str:
        if v["verdict"] == "wrong":  # how far off: the referee's larger residual
            return f"**wrong** ({max(v['primal'] or 0.0, v['dual'] or 0.0):.1g})"
        return "ok" if v["verdict"] == "right" else "-"

    lines += ["", "| problem | n | m | " + " | ".join(solvers) + " |", "|---|---|---|" + "---|" * len(solvers)]
    for name, row in mm["problems"].items():
        cells = " | ".join(mark(row[s]) for s in solvers)
        lines.append(f"| {name} | {row['n']} | {row['m']} | {cells} |")
    cold_how = (
        f"cold: {rd['cold_problems']} problems, each solved {rd['cold_repeats']} times by both in turn, a "
        "problem's time the median of its repeats"
        if "cold_repeats" in rd
        else f"cold: {rd['cold_problems']} problems"
    )
    lines += [
        "",
        f"Random dense QPs, n {rd['n']}, m {rd['m']} (rg_qp: the C call alone (QPSolver.solve_prepared), "
        f"DAQP through its binding; {cold_how}; "
        f"warm: {rd['sequences']} sequences of {rd['ticks']} drifting ticks, DAQP warm-started with the last "
        f"active set):",
        "",
        "| | rg_qp median [us] | rg_qp p99 [us] | DAQP median [us] | DAQP p99 [us] | rg_qp / DAQP (median) |",
        "|---|---|---|---|---|---|",
    ]
    for kind in ("cold", "warm"):
        o, d = rd[f"rg_qp_{kind}"], rd[f"daqp_{kind}"]
        lines.append(
            f"| {kind} | {o['us_median']:.1f} | {o['us_p99']:.1f} | {d['us_median']:.1f} | {d['us_p99']:.1f} "
            f"| {o['us_median'] / d['us_median']:.2f} |"
        )
    if "cold_ratio" in rd:
        r = rd["cold_ratio"]
        lines += [
            "",
            f"Cold, problem by problem: rg_qp / DAQP median {r['median']:.2f} (p10 {r['p10']:.2f}, "
            f"p90 {r['p90']:.2f}).",
        ]
    return [*lines, "", f"Largest difference of x between the two: {rd['max_abs_x_diff']:.1g}.", ""]
