"""Pinocchio's own generated code (CppADCodeGen) as the third side of the dynamics bench.

Pinocchio generates code by taping its algorithms with CppAD on ``CppAD::cg::CG<double>`` scalars and
writing the tape out as C (``pinocchio/codegen/cppadcg-algo.hpp``: the ``CodeGenBase`` classes; the
``pin`` wheel ships the headers, ``cmeel-cppad`` and ``cmeel-cppadcodegen`` the tools'). For one
model, :func:`build`:

1. compiles ``bench/pinocchio_codegen.cpp`` once per machine (``build/bench/pinocchio/codegen``,
   minutes and gigabytes, announced), a program that writes every variant's C for a saved model:
   Pinocchio's shipped classes (``CodeGenCRBA`` and ``CodeGenABA`` in the WORLD convention,
   ``CodeGenRNEA``, ``CodeGenRNEADerivatives``) and, written the same way on ``CodeGenBase``, what it
   does not ship (``crba`` and ``aba`` in the LOCAL convention, ``nonLinearEffects``, the RNEA
   derivatives without ``dtau_da``);
2. runs it on the model (cached by the model's text and the program);
3. compiles each ``<variant>_forward_zero.c`` with the generated code's optimisation flags (``-O3
   -march=native -ffp-contract=fast``, C99; its C is not warning-clean, so without ``-Werror``), each
   in a file that defines ``rg_pcg_<variant>(x, y)`` around it, so that the harness calls it directly.

The harness (``bench/pinocchio_harness.cpp``) times every variant beside ours and plain Pinocchio and
the fastest per quantity is the reference. Anything missing makes :func:`build` return a
:class:`~bench.native.Skip` with the reason; the harness then has an empty table and the column says why.
"""

from __future__ import annotations

import concurrent.futures
import os
from dataclasses import dataclass
from pathlib import Path

from base import paths
from bench.native import SDK, Skip, step, write_changed
from codegen.build import BuildError, precision_flags, require

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "pinocchio_codegen.cpp"
#: The generated code's optimisation flags, as for our generated C (bench.pinocchio.CFLAGS) but the
#: warnings: CppADCodeGen's C has unused parameters and declarations after statements.
CFLAGS = ["-std=c99", "-O3", "-march=native", "-ffp-contract=fast", *precision_flags("double")]
CXX = "g++"
CXXFLAGS = ["-std=c++17", "-O1", "-DNDEBUG"]  # the generator's own speed does not matter
#: Each quantity's variant that was the fastest on the biped (nv 18: crba and aba LOCAL 0.65x and 0.80x
#: of the stock WORLD classes, the RNEA derivatives without dtau_da 0.93x the stock class): where the
#: compile of every variant would take long (the scaling robots), only these are built.
FASTEST = ("pcg_crba_local", "pcg_nle", "pcg_rnea", "pcg_aba_local", "pcg_rnea_derivatives")
NEED = ("include/cppad/cg.hpp", "include/pinocchio/codegen/cppadcg-algo.hpp", "lib/libcppad_lib.so")


@dataclass(frozen=True)
class Variant:
    """One quantity's generated variant: ``rg_pcg_<name>`` in ``objs`` (its wrapper's, then those of
    the parts CppADCodeGen split a long function into, ``<name>_forward_zero__<k>.c``)."""

    quantity: str
    name: str
    label: str
    objs: tuple[Path, ...]


@dataclass(frozen=True)
class Built:
    variants: tuple[Variant, ...]
    commands: tuple[tuple[str, ...], ...]
    #: Per variant: its C's bytes, the compile's seconds and gcc's peak MB; "generate": the generator's run.
    cost: dict[str, dict[str, float]]


def missing(sdk: SDK) -> Skip | None:
    """Why the SDK cannot generate code (CppAD or CppADCodeGen absent), or None."""
    lacking = [n for n in NEED if not (sdk.prefix / n).is_file()]
    if lacking:
        return Skip(
            f"no Pinocchio code generation: {sdk.prefix} lacks {', '.join(lacking)} "
            "(pip install cmeel-cppad cmeel-cppadcodegen)"
        )
    return None


def generator(sdk: SDK, may_compile: bool) -> tuple[Path, list[str]]:
    """``build/bench/pinocchio/codegen``, the program that writes the variants (compiled once; slow)."""
    folder = paths.build_dir() / "bench" / "pinocchio"
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "codegen"
    cmd = [
        require(CXX),
        *CXXFLAGS,
        *sdk.cxx_flags(),
        str(SOURCE),
        "-o",
        str(exe),
        f"-L{sdk.libdir}",
        f"-Wl,-rpath,{sdk.libdir}",
        "-lboost_serialization",
        "-lcppad_lib",
    ]
    say = f"bench: compiling Pinocchio's code generator ({exe}: about 6 min and 6.2 GB here, once per Pinocchio)"
    step(cmd, [SOURCE, sdk.prefix / "include/pinocchio/config.hpp", sdk.prefix / NEED[0]], exe, may_compile, say)
    return exe, cmd


def wrapper(name: str) -> str:
    """The C file that compiles one variant and calls it as ``int rg_pcg_<name>(x, y)``."""
    return (
        f"/* Pinocchio's generated {name}, called with its input and output arrays. Written by\n"
        " * bench/pinocchio_codegen.py. */\n"
        f'#include "{name}_forward_zero.c"\n'
        f"int rg_pcg_{name}(const double *x, double *y);\n"
        f"int rg_pcg_{name}(const double *x, double *y) {{\n"
        "  double const *in[1];\n"
        "  double *out[1];\n"
        "  struct LangCAtomicFun atomic = {0, 0, 0};\n"
        "  in[0] = x;\n"
        "  out[0] = y;\n"
        f"  {name}_forward_zero(in, out, atomic);\n"
        "  return 0;\n"
        "}\n"
    )


def table(variants: tuple[Variant, ...] | list[Variant]) -> str:
    """The C table through which the harness finds the variants (empty: a valid, empty table)."""
    lines = [
        "typedef struct {",
        "  const char *quantity, *name, *label;",
        "  int (*call)(const double *x, double *y);",
        "} rg_pcg_fn;",
    ]
    lines += [f"int rg_pcg_{v.name}(const double *x, double *y);" for v in variants]
    lines.append("extern const rg_pcg_fn rg_pcg_fns[];")
    lines.append("extern const int rg_pcg_n;")
    rows = [f'{{"{v.quantity}", "{v.name}", "{v.label}", rg_pcg_{v.name}}}' for v in variants]
    lines.append("const rg_pcg_fn rg_pcg_fns[] = {" + (", ".join(rows) if rows else "{0, 0, 0, 0}") + "};")
    lines.append(f"const int rg_pcg_n = {len(rows)};")
    return "\n".join(lines) + "\n"


def build(
    sdk: SDK, pin_model: Path, folder: Path, cc: str, may_compile: bool = True, only: tuple[str, ...] = ()
) -> Built | Skip:
    """Every variant of Pinocchio's generated code for the model saved in ``pin_model`` (or those in
    ``only``), in ``folder``."""
    lacking = missing(sdk)
    if lacking:
        return lacking
    exe, exe_cmd = generator(sdk, may_compile)
    out = folder / "pcg"
    out.mkdir(parents=True, exist_ok=True)
    listing = out / "variants.txt"
    gen_cmd = [str(exe), str(pin_model), str(out), *([",".join(only)] if only else [])]
    say = f"bench: Pinocchio generating code for {pin_model.parent.name}"
    cost: dict[str, dict[str, float]] = {"generate": step(gen_cmd, [exe, pin_model], listing, may_compile, say) or {}}
    rows = [ln.split(" ", 2) for ln in listing.read_text().splitlines() if ln.strip()]
    if not rows or any(len(r) != 3 for r in rows):
        raise BuildError(f"{listing} lists no variants")
    variants, jobs = [], []
    for quantity, name, label in rows:
        src = out / name / f"{name}_forward_zero.c"
        if not src.is_file():
            raise BuildError(f"Pinocchio's generator wrote no {src}")
        wrap = write_changed(out / f"rg_pcg_{name}.c", wrapper(name))
        parts = sorted(src.parent.glob(f"{name}_forward_zero__*.c"))
        objs = [out / f"rg_pcg_{name}.o", *(out / f"{p.stem}.o" for p in parts)]
        for c_file, inputs, obj in zip([wrap, *parts], [[wrap, src], *([p] for p in parts)], objs, strict=True):
            jobs.append((name, [cc, *CFLAGS, f"-I{src.parent}", "-c", str(c_file), "-o", str(obj)], inputs, obj))
        variants.append(Variant(quantity, name, label, tuple(objs)))
        cost[name] = {"c_bytes": sum(f.stat().st_size for f in [src, *parts])}
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        spent = list(pool.map(lambda job: step(job[1], job[2], job[3], may_compile), jobs))
    for (name, *_), c in zip(jobs, spent, strict=True):  # a split variant's compiles: summed seconds, largest peak
        c = c or {}
        cost[name]["seconds"] = round(cost[name].get("seconds", 0.0) + c.get("seconds", 0.0), 3)
        cost[name]["peak_mb"] = max(cost[name].get("peak_mb", 0.0), c.get("peak_mb", 0.0))
    commands = (tuple(exe_cmd), tuple(gen_cmd), *(tuple(j[1]) for j in jobs))
    return Built(tuple(variants), commands, cost)
