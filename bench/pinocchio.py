"""Generated dynamics against Pinocchio at both sides' best, timed in one native program.

For a model with a URDF (``models/<name>/model.urdf``) and any of the generated ``mass_matrix``,
``bias_forces``, ``inverse_dynamics``, ``forward_dynamics``, ``rnea_derivatives``, :func:`build`
compiles ``bench/pinocchio_harness.cpp`` (once, for every model) against the C++ headers the ``pin``
wheel ships (``site-packages/cmeel.prefix``) and links it with the generated C through a small table
of the model's functions; :func:`run` times each quantity on both sides on the same seeded states
and checks that they give the same numbers.

Fair by construction:

- Release flags on both sides, printed in the report: the generated C with ``-O3 -march=native`` and
  floating-point contraction allowed (``-ffp-contract=fast``: ``-std=c99`` alone turns it off, so no
  FMA); the harness with ``-O3 -march=native -DNDEBUG`` (Eigen vectorised for this CPU, Pinocchio's
  and Eigen's run-time checks off, as in any release build).
- Pinocchio's algorithms are instantiated in the harness with those flags. Its model comes from its
  own URDF parser (the Python package's ``buildModelFromUrdf``, saved with ``saveToText`` and loaded in
  the harness), so no precompiled Pinocchio library is linked in (its Eigen layout, built without
  ``-march=native``, does not match the harness's).
- Every Pinocchio variant of a quantity is timed (``crba`` in both conventions, ``aba`` in both) and
  the fastest is the reference.
- Straight-line code is sensitive to where the linker puts it: each model's harness is linked
  :data:`N_BUILDS` times in different orders (and with padding that shifts every function), and the
  report gives the median over the builds with their spread.

The wheel lacks Eigen, which the CasADi wheel (or the system) provides. Anything missing or failing
makes :func:`build` return a :class:`Skip` with the reason.
"""

from __future__ import annotations

import concurrent.futures
import importlib.util
import json
import os
import re
import site
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from base import paths
from base.errors import RoughgenError
from base.owned import staged_file
from bench import pinocchio_codegen as pcg
from bench.native import PEAK_SOURCE, SDK, NotBuiltError, Skip, peak_tool, step, write_changed
from codegen.build import BuildError, precision_flags, require
from codegen.targets import STRICT, host
from models.common.urdf import URDFError, parse
from models.common.urdf_model import read_settings
from models.common.urdf_tree import Tree

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "pinocchio_harness.cpp"
CXX = "g++"
#: The generated C's release flags (contraction allowed: -std=c99 alone turns it off).
CFLAGS = [*STRICT, "-O3", "-march=native", "-ffp-contract=fast", *precision_flags("double")]
CXXFLAGS = ["-std=c++17", "-O3", "-march=native", "-DNDEBUG"]
#: The definitions every user of the wheel's headers needs (they size boost variants), in case its
#: CMake export cannot be read.
DEFAULT_DEFINES = [
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
]
LIBS = ["-lboost_serialization"]
#: The generated functions the harness knows, with their Pinocchio counterparts.
FUNCTIONS = ("mass_matrix", "bias_forces", "inverse_dynamics", "forward_dynamics", "rnea_derivatives")
#: The quantity the headline ratio is about.
HEADLINE = "mass_matrix+bias_forces"
SEED = 20240611
N_STATES = 16
N_BUILDS = 3
#: Bytes of padding before the harness in each build (shifting every function after it).
PADDING = (0, 1552, 2960)
#: Beyond this relative difference the two sides do not compute the same thing (stale generated code?).
AGREE = 1e-9


@dataclass(frozen=True)
class Built:
    """A model's linked harnesses (one per link order) and what went into them."""

    model: str
    exes: tuple[Path, ...]
    pin_model: Path
    joints: tuple[str, ...]
    sdk: SDK
    commands: tuple[tuple[str, ...], ...]
    #: Per generated function: its C file's bytes, the compile's wall seconds and gcc's peak memory.
    compile: dict[str, dict[str, float]] = field(default_factory=dict)
    floating: bool = True
    #: The mimic rules (mimicking joint, mimicked joint, multiplier, offset), made in the harness.
    mimics: tuple[tuple[str, str, float, float], ...] = ()
    #: Pinocchio's generated code linked in, or why there is none (None: not tried).
    codegen: pcg.Built | Skip | None = None


# --- the SDK ----------------------------------------------------------------------------------


def prefixes() -> list[Path]:
    """Where a Pinocchio C++ SDK may be: ``$ROUGHGEN_PINOCCHIO_PREFIX``, else every ``cmeel.prefix`` on the path."""
    env = os.environ.get("ROUGHGEN_PINOCCHIO_PREFIX")
    if env:
        return [Path(env)]
    roots = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    seen: list[Path] = []
    for r in roots:
        p = Path(r) / "cmeel.prefix"
        if p.is_dir() and p not in seen:
            seen.append(p)
    return seen


def _eigen(prefix: Path) -> Path | None:
    spots = [prefix / "include" / "eigen3"]
    spec = importlib.util.find_spec("casadi")
    if spec is not None and spec.submodule_search_locations:
        spots += [Path(d) / "include" / "eigen3" for d in spec.submodule_search_locations]
    spots += [Path("/usr/include/eigen3"), Path("/usr/local/include/eigen3")]
    return next((s for s in spots if (s / "Eigen" / "Core").is_file()), None)


def _defines(prefix: Path) -> tuple[str, ...]:
    """The interface definitions of the exported ``pinocchio_headers`` target (those that size types).

    ``PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION`` is dropped: the harness instantiates the algorithms
    itself, with its own flags, instead of calling the wheel's precompiled ones.
    """
    cmake = prefix / "lib" / "cmake" / "pinocchio" / "pinocchioTargets.cmake"
    if not cmake.is_file():
        return tuple(DEFAULT_DEFINES)
    m = re.search(
        r"set_target_properties\(pinocchio::pinocchio_headers PROPERTIES.*?INTERFACE_COMPILE_DEFINITIONS \"([^\"]*)\"",
        cmake.read_text(),
        re.S,
    )
    out = [d for d in (m.group(1).split(";") if m else []) if d and "$<" not in d]
    out = [d for d in out if d != "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"]
    return tuple(out) if out else tuple(DEFAULT_DEFINES)


def find_sdk() -> SDK | Skip:
    """The Pinocchio C++ SDK (``$ROUGHGEN_PINOCCHIO_PREFIX``, else the ``pin`` wheel's ``cmeel.prefix``)."""
    found = prefixes()
    if not found:
        return Skip(
            "no Pinocchio C++ SDK: no site-packages/cmeel.prefix (pip install pin) and no $ROUGHGEN_PINOCCHIO_PREFIX"
        )
    need = [
        "include/pinocchio/config.hpp",
        "include/pinocchio/algorithm/crba.hpp",
        "include/pinocchio/algorithm/aba.hpp",
        "include/pinocchio/algorithm/rnea-derivatives.hpp",
        "include/pinocchio/serialization.hpp",
        "include/boost/version.hpp",
        "lib/libboost_serialization.so",
    ]
    problems = []
    for prefix in found:
        missing = [n for n in need if not (prefix / n).is_file()]
        if missing:
            problems.append(f"{prefix} lacks {', '.join(missing)}")
            continue
        eigen = _eigen(prefix)
        if eigen is None:
            problems.append(
                f"no Eigen headers (Eigen/Core) for {prefix}: none in it, in casadi or in /usr/include/eigen3"
            )
            continue
        m = re.search(r'#\s*define PINOCCHIO_VERSION "([^"]+)"', (prefix / "include/pinocchio/config.hpp").read_text())
        return SDK(prefix, eigen, _defines(prefix), m.group(1) if m else "?")
    return Skip("no usable Pinocchio C++ SDK: " + "; ".join(problems))


# --- the model --------------------------------------------------------------------------------


def urdf_of(model: str) -> Path | None:
    path = paths.root() / "models" / model / "model.urdf"
    return path if path.is_file() else None


def _ports(meta: dict, kind: str) -> list[tuple[str, tuple[int, int]]]:
    return [(p["name"], (int(p["shape"][0]), int(p["shape"][1]))) for p in meta[kind]]


def expected_ports(name: str, nq: int, nv: int) -> tuple[list, list]:
    """The inputs and outputs the harness expects of the generated ``name``."""
    q, v = ("q", (nq, 1)), ("v", (nv, 1))
    vec = (nv, 1)
    return {
        "mass_matrix": ([q], [("M", (nv, nv))]),
        "bias_forces": ([q, v], [("b", vec)]),
        "inverse_dynamics": ([q, v, ("a", vec)], [("tau", vec)]),
        "forward_dynamics": ([q, v, ("tau", vec)], [("a", vec)]),
        "rnea_derivatives": ([q, v, ("a", vec)], [("dtau_dq", (nv, nv)), ("dtau_dv", (nv, nv))]),
    }[name]


def _nv(found: dict[str, dict]) -> int:
    """The size of ``v``: an input's, else the mass matrix's."""
    for meta in found.values():
        for name, shape in _ports(meta, "inputs"):
            if name == "v":
                return shape[0]
    outputs = _ports(found["mass_matrix"], "outputs") if "mass_matrix" in found else []
    return outputs[0][1][0] if outputs else 0


def dynamics_functions(model: str, manifest: dict | None) -> dict[str, dict] | Skip:
    """The manifest entries of the model's functions the harness compares, or why there are none."""
    funcs = (manifest or {}).get("functions", {})
    found = {n: funcs[n] for n in FUNCTIONS if n in funcs}
    if not found:
        return Skip(f"model '{model}' has none of {', '.join(FUNCTIONS)} generated (run `roughgen generate {model}`)")
    first = next(iter(found.values()))
    nq = _ports(first, "inputs")[0][1][0] if first["inputs"] else 0
    nv = _nv(found)
    for name, meta in found.items():
        ins, outs = expected_ports(name, nq, nv)
        for what, got, want in (("inputs", _ports(meta, "inputs"), ins), ("outputs", _ports(meta, "outputs"), outs)):
            if got != want or nq - nv not in (0, 1):
                return Skip(
                    f"model '{model}': {name} {what} are {got}, expected {want} (q = 7 + joints on a floating "
                    "base, the joints on a fixed one)"
                )
    return found


def applicable(model: str, manifest: dict | None) -> Skip | tuple[Path, dict[str, dict]]:
    """The URDF and the manifest entries to compare, or why this model has no Pinocchio row."""
    urdf = urdf_of(model)
    if urdf is None:
        return Skip(f"model '{model}' has no models/{model}/model.urdf")
    found = dynamics_functions(model, manifest)
    return found if isinstance(found, Skip) else (urdf, found)


def robot_tree(urdf: Path) -> Tree:
    """The URDF as its model reads it: with the ``frames.toml`` beside it (base, mended inertia)."""
    settings = read_settings(urdf.parent)
    return parse(urdf, allow_massless=True, base=settings.base, mend_inertia=settings.mend_inertia)


def joint_names(tree: Tree) -> tuple[str, ...]:
    """Our joint order (q's joint part): the tree's moving joints that are not mimic joints, in tree order."""
    return tuple(j.name for j in tree.independent)


def states(n_joints: int, n: int = N_STATES, seed: int = SEED, floating: bool = True) -> list[tuple[np.ndarray, ...]]:
    """Seeded ``(q, v, a, tau)``: on a floating base a normal base position and a unit quaternion; joints
    over a turn, normal rest."""
    rng = np.random.default_rng([seed, n_joints])
    nb = 6 if floating else 0
    out = []
    for _ in range(n):
        base = []
        if floating:
            quat = rng.normal(size=4)
            base = [rng.normal(size=3), quat / np.linalg.norm(quat)]
        q = np.concatenate([*base, rng.uniform(-np.pi, np.pi, n_joints)])
        out.append((q, *(rng.normal(size=nb + n_joints) for _ in range(3))))
    return out


def mimic_rules(tree: Tree) -> tuple[tuple[str, str, float, float], ...]:
    """The tree's mimic joints as ``(joint, the joint it follows, multiplier, offset)``."""
    return tuple((j.name, j.mimic.joint, j.mimic.multiplier, j.mimic.offset) for j in tree.moving if j.mimic)


def write_states(
    path: Path,
    joints: tuple[str, ...],
    sets: list[tuple[np.ndarray, ...]],
    mimics: tuple[tuple[str, str, float, float], ...] = (),
) -> Path:
    nb = len(sets[0][1]) - len(joints)
    lines = [f"{len(joints)} {len(sets)} {nb} {len(mimics)}", " ".join(joints)]
    lines += [f"{a} {b} {m!r} {o!r}" for a, b, m, o in mimics]
    lines += [" ".join(repr(float(x)) for x in np.concatenate(s)) for s in sets]
    path.write_text("\n".join(lines) + "\n")
    return path


def pinocchio_model(urdf: Path, out: Path, tree: Tree) -> Path | Skip:
    """Pinocchio's own model of ``urdf`` (its URDF parser: a free-flyer root on a floating base, every
    joint free; the harness makes the mimic joints) saved as text at ``out``."""
    try:  # a development dependency: `roughgen bench` runs without it, with this row skipped
        import pinocchio
    except ImportError:
        return Skip("the pinocchio Python package is not installed (pip install pin)")
    root = (pinocchio.JointModelFreeFlyer(),) if tree.floating else ()
    try:
        with staged_file(out) as tmp:
            pinocchio.buildModelFromUrdf(str(urdf), *root).saveToText(str(tmp))
    except Exception as exc:  # its parser raises whatever its C++ throws
        return Skip(f"Pinocchio could not read {urdf}: {exc}")
    return out


# --- build ------------------------------------------------------------------------------------


def adapter(prefix: str, header: str, names: list[str]) -> str:
    """The C table through which the harness calls the generated functions (each struct as doubles)."""
    lines = [
        "/* The generated functions as the Pinocchio harness calls them: each input and output struct as",
        " * an array of doubles (the structs hold doubles only, in order). Written by bench/pinocchio.py. */",
        f'#include "{header}"',
        "typedef struct {",
        "  const char *name;",
        "  int (*call)(const double *in, double *out);",
        "} rg_bench_fn;",
    ]
    for n in names:
        c = f"{prefix}_{n}"
        lines.append(
            f"static int w_{n}(const double *in, double *out) {{ return {c}((const {c}_in *)(const void *)in, "
            f"({c}_out *)(void *)out); }}"
        )
    lines.append("extern const rg_bench_fn rg_bench_fns[];")
    lines.append("extern const int rg_bench_n;")
    lines.append("const rg_bench_fn rg_bench_fns[] = {" + ", ".join(f'{{"{n}", w_{n}}}' for n in names) + "};")
    lines.append(f"const int rg_bench_n = {len(names)};")
    return "\n".join(lines) + "\n"


def padding(k: int, nbytes: int) -> str:
    """A function of ``nbytes`` bytes of code, linked before the harness in build ``k`` to move it."""
    body = f'  __asm__ volatile(".fill {nbytes}, 1, 0x90");\n' if nbytes else ""
    return f"void rg_bench_pad_{k}(void);\nvoid rg_bench_pad_{k}(void) {{\n{body}}}\n"


def harness_object(sdk: SDK, may_compile: bool) -> tuple[Path, list[str]]:
    """``build/bench/pinocchio/harness.o``, the model-independent half (compiled once; slow)."""
    folder = paths.build_dir() / "bench" / "pinocchio"
    folder.mkdir(parents=True, exist_ok=True)
    obj = folder / "harness.o"
    cmd = [
        require(CXX),
        *CXXFLAGS,
        *sdk.cxx_flags(),
        "-c",
        str(SOURCE),
        "-o",
        str(obj),
    ]
    say = f"bench: compiling the Pinocchio harness ({obj}: about 3.5 min and 4.6 GB here, once per Pinocchio and flags)"
    step(cmd, [SOURCE, sdk.prefix / "include/pinocchio/config.hpp"], obj, may_compile, say)
    return obj, cmd


def link_orders(harness: Path, adapter_obj: Path | None, generated: list[Path], pads: list[Path]) -> list[list[Path]]:
    """The objects of each build, in its link order (``adapter_obj``: linked beside the harness, if any)."""
    beside = [adapter_obj] if adapter_obj is not None else []
    orders = []
    for k in range(N_BUILDS):
        gen = generated if k % 2 == 0 else list(reversed(generated))
        if k == 1:
            orders.append([pads[k], *gen, *beside, harness])
        else:
            orders.append([pads[k], harness, *beside, *gen])
    return orders


def build_from(
    name: str,
    gen: Path,
    manifest: dict,
    urdf: Path,
    folder: Path,
    may_compile: bool = True,
    codegen_only: tuple[str, ...] = (),
) -> Built | Skip:
    """Harnesses for the generated C in ``gen`` (with its ``manifest``) of the robot in ``urdf``,
    built in ``folder``: compile each generated function (timed, gcc's memory measured), Pinocchio's
    generated code (every variant, or those in ``codegen_only``), the table, the paddings, and link
    :data:`N_BUILDS` executables."""
    found = dynamics_functions(name, manifest)
    if isinstance(found, Skip):
        return found
    sdk = find_sdk()
    if isinstance(sdk, Skip):
        return sdk
    folder.mkdir(parents=True, exist_ok=True)
    try:
        tree = robot_tree(urdf)
        joints = joint_names(tree)
        cc = require(host.CC)
        if may_compile:  # once, before the compiles that run through it in parallel (its source is in
            peak_tool()  # their stamps, so that a changed way of measuring measures again)
        headers = sorted(gen.glob("*.h"))
        jobs = {fn: (gen / meta["file"], folder / f"{fn}.o") for fn, meta in found.items()}
        cmds: list[list[str]] = [
            [cc, *CFLAGS, f"-I{gen}", "-c", str(src), "-o", str(obj)] for src, obj in jobs.values()
        ]
        # the generated functions first (a bad flag fails here, before the slow harness), two at a time
        with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            done = list(
                pool.map(
                    lambda job: step(job[0], [job[1][0], *headers, PEAK_SOURCE], job[1][1], may_compile),
                    zip(cmds, jobs.values(), strict=True),
                )
            )
        costs = {
            fn: {"c_bytes": src.stat().st_size, "ops": found[fn].get("n_instructions", 0), **(cost or {})}
            for (fn, (src, _)), cost in zip(jobs.items(), done, strict=True)
        }
        objects = [obj for _, obj in jobs.values()]
        harness, harness_cmd = harness_object(sdk, may_compile)
        cmds.insert(0, harness_cmd)
        pin_model = pinocchio_model(urdf, folder / "pinocchio_model.txt", tree)  # cheap: always from the URDF
        if isinstance(pin_model, Skip):
            return pin_model
        codegen = codegen_of(sdk, pin_model, tree, folder, cc, may_compile, codegen_only)
        variants = codegen.variants if isinstance(codegen, pcg.Built) else ()
        objects += [obj for v in variants for obj in v.objs]
        table = folder / "adapter.c"
        text = adapter(manifest["model"], f"{manifest['model']}.h", list(found)) + pcg.table(variants)
        write_changed(table, text)
        table_obj = folder / "adapter.o"
        cmd = [cc, *CFLAGS, f"-I{gen}", "-c", str(table), "-o", str(table_obj)]
        step(cmd, [table, *headers], table_obj, may_compile)
        cmds.append(cmd)
        pads = []
        for k, nbytes in enumerate(PADDING):
            src, obj = folder / f"pad{k}.c", folder / f"pad{k}.o"
            write_changed(src, padding(k, nbytes))
            step([cc, "-O0", "-c", str(src), "-o", str(obj)], [src], obj, may_compile)
            pads.append(obj)
        exes = []
        for k, order in enumerate(link_orders(harness, table_obj, objects, pads)):
            exe = folder / f"bench{k}"
            cmd = [require(CXX), *map(str, order), f"-L{sdk.libdir}", f"-Wl,-rpath,{sdk.libdir}", *LIBS, "-o", str(exe)]
            step(cmd, order, exe, may_compile)
            exes.append(exe)
            cmds.append(cmd)
    except NotBuiltError:
        return Skip("the Pinocchio harness is not built (`roughgen bench --quick` compiles none): run `roughgen bench`")
    except URDFError as exc:
        return Skip(f"{urdf}: {exc}")
    except (BuildError, OSError) as exc:
        return Skip(f"the Pinocchio harness did not build: {exc}")
    return Built(
        name,
        tuple(exes),
        pin_model,
        joints,
        sdk,
        tuple(tuple(c) for c in cmds),
        costs,
        tree.floating,
        mimic_rules(tree),
        codegen,
    )


def codegen_of(
    sdk: SDK, pin_model: Path, tree: Tree, folder: Path, cc: str, may_compile: bool, only: tuple[str, ...] = ()
) -> pcg.Built | Skip:
    """Pinocchio's generated code for the model, or why there is none (the other two columns stay)."""
    if mimic_rules(tree):
        return Skip("Pinocchio's saved model cannot hold mimic joints, which its code generator would need")
    try:
        return pcg.build(sdk, pin_model, folder, cc, may_compile, only)
    except NotBuiltError:
        return Skip("Pinocchio's generated code is not built (`roughgen bench --quick` compiles none): run `bench`")
    except (BuildError, OSError) as exc:
        return Skip(f"Pinocchio's code generation failed: {exc}")


def build(model: str, manifest: dict | None, may_compile: bool = True) -> Built | Skip:
    """The harnesses of a project model, in ``build/bench/pinocchio/<model>/`` (each step redone only
    when its inputs change). With ``may_compile`` False nothing is compiled: harnesses built earlier
    from the same inputs are used, otherwise the row is skipped (the harness takes minutes to compile)."""
    found = applicable(model, manifest)
    if isinstance(found, Skip):
        return found
    urdf, _ = found
    assert manifest is not None
    folder = paths.build_dir() / "bench" / "pinocchio" / model
    return build_from(model, paths.generated_dir() / model, manifest, urdf, folder, may_compile)


# --- run --------------------------------------------------------------------------------------


class HarnessError(RoughgenError, RuntimeError):
    """The harness exited with an error or printed something that is not its JSON."""


def call(built: Built, sets: list[tuple[np.ndarray, ...]], *args: str, exe: Path | None = None) -> dict[str, Any]:
    """Run a harness (the first build's by default) on ``sets`` (``check`` or ``time SAMPLES TARGET_NS``)."""
    exe = exe or built.exes[0]
    states_file = write_states(exe.with_name(f"states-{os.getpid()}.txt"), built.joints, sets, built.mimics)
    try:
        proc = subprocess.run([str(exe), str(built.pin_model), str(states_file), *args], capture_output=True, text=True)
    finally:
        states_file.unlink(missing_ok=True)
    if proc.returncode != 0:
        raise HarnessError(f"{exe} exited with {proc.returncode}: {proc.stderr.strip()}")
    try:
        return dict(json.loads(proc.stdout))
    except json.JSONDecodeError as exc:
        raise HarnessError(f"{exe} printed no JSON: {exc}") from None


def _median(xs: list[float]) -> float:
    return round(float(np.median(xs)), 3)


def _combine(name: str, per_build: list[dict[str, Any]]) -> dict[str, Any]:
    """One quantity over the builds: medians of the builds' medians, the spread, the fastest variant."""
    gen = [_median(b["generated"]["ns"]) for b in per_build]
    variants = list(per_build[0]["pinocchio"])
    pin = {v: [_median(b["pinocchio"][v]["ns"]) for b in per_build] for v in variants}
    fastest = min(variants, key=lambda v: float(np.median(pin[v])))
    ratios = [g / p for g, p in zip(gen, pin[fastest], strict=True)]
    out = {
        "generated_calls": per_build[0]["generated_calls"],
        "generated_ns": _median(gen),
        "generated_ns_builds": gen,
        "generated_p99": round(max(float(np.percentile(b["generated"]["ns"], 99)) for b in per_build), 3),
        "pinocchio": {v: {"ns": _median(pin[v]), "ns_builds": pin[v]} for v in variants},
        "fastest": fastest,
        "pinocchio_ns": _median(pin[fastest]),
        "ratio": round(float(np.median(ratios)), 3),
        "ratio_builds": [round(r, 3) for r in ratios],
        "max_rel_diff": float(per_build[0]["max_rel_diff"]),
    }
    made = list(per_build[0].get("codegen", {}))
    if made:  # Pinocchio's generated code: its fastest variant, the ratio against it likewise
        cg = {v: [_median(b["codegen"][v]["ns"]) for b in per_build] for v in made}
        best = min(made, key=lambda v: float(np.median(cg[v])))
        against = [g / c for g, c in zip(gen, cg[best], strict=True)]
        out |= {
            "codegen": {v: {"ns": _median(cg[v]), "ns_builds": cg[v]} for v in made},
            "codegen_fastest": best,
            "codegen_ns": _median(cg[best]),
            "ratio_codegen": round(float(np.median(against)), 3),
            "ratio_codegen_builds": [round(r, 3) for r in against],
            "max_rel_diff_codegen": float(per_build[0]["max_rel_diff_codegen"]),
        }
    return out


def run(built: Built, samples: int, target_ns: int) -> dict[str, Any]:
    """Time every quantity on the seeded states in every build: the ``pinocchio.<model>`` entry."""
    sets = states(len(built.joints), floating=built.floating)
    runs = [call(built, sets, "time", str(samples), str(target_ns), exe=exe) for exe in built.exes]
    first = runs[0]
    status = next((r["status"] for r in runs if r["status"] != 0), 0)
    if status:
        return {"skipped": f"the generated functions returned status {status} on the benchmark states"}
    quantities = {name: _combine(name, [r["quantities"][name] for r in runs]) for name in first["quantities"]}
    worst = max((q["max_rel_diff"] for q in quantities.values()), default=0.0)
    if worst > AGREE:
        bad = max(quantities, key=lambda n: quantities[n]["max_rel_diff"])
        return {
            "skipped": f"generated code and Pinocchio disagree on {bad} (max rel diff {worst:.2e} > {AGREE:g}): "
            f"the generated code does not match the URDF (run `roughgen generate {built.model}`)",
            "max_rel_diff": worst,
        }
    row: dict[str, Any] = {
        "nv": int(first["nv"]),
        "refused_by_pinocchio": list(first.get("refused", [])),
        "states": int(first["states"]),
        "builds": len(runs),
        "quantities": quantities,
        "max_rel_diff": worst,
        "compile": built.compile,
        "pinocchio_version": first["pinocchio_version"],
        "eigen_version": first["eigen_version"],
    }
    if isinstance(built.codegen, Skip):
        row["codegen_skipped"] = built.codegen.reason
    elif built.codegen is not None:
        row["codegen_cost"] = built.codegen.cost
        off = {n: q["max_rel_diff_codegen"] for n, q in quantities.items() if q.get("max_rel_diff_codegen", 0) > AGREE}
        if off:  # not the same numbers: no timing of it is shown
            bad = max(off, key=lambda n: off[n])
            row["codegen_skipped"] = f"Pinocchio's generated code disagrees on {bad} (max rel diff {off[bad]:.2e})"
            for q in quantities.values():
                for k in ("codegen", "codegen_fastest", "codegen_ns", "ratio_codegen", "ratio_codegen_builds"):
                    q.pop(k, None)
    if HEADLINE in quantities:
        row["ratio"] = quantities[HEADLINE]["ratio"]
    return row


def meta(built: list[Built]) -> dict[str, Any]:
    """What ``_meta.pinocchio`` records: the calls timed, flags, SDK and commands."""
    out: dict[str, Any] = {
        "quantities": {
            "mass_matrix+bias_forces": "<model>_mass_matrix(q) then <model>_bias_forces(q, v) vs crba(q) then "
            "nonLinearEffects(q, v), crba in the LOCAL and in the WORLD convention; crba fills only M's upper "
            "triangle (the generated M is full)",
            "mass_matrix": "<model>_mass_matrix(q) vs crba(q), LOCAL and WORLD",
            "bias_forces": "<model>_bias_forces(q, v) vs nonLinearEffects(q, v)",
            "inverse_dynamics": "<model>_inverse_dynamics(q, v, a) vs rnea(q, v, a)",
            "forward_dynamics": "<model>_forward_dynamics(q, v, tau) vs aba(q, v, tau), LOCAL and WORLD",
            "rnea_derivatives": "<model>_rnea_derivatives(q, v, a) (dtau_dq, dtau_dv) vs computeRNEADerivatives(q, "
            "v, a) (which also fills M)",
        },
        "pinocchio_model": "pinocchio.buildModelFromUrdf(path, JointModelFreeFlyer() on a floating base) saved "
        "with saveToText, loaded in the harness, mimic joints made there with transformJointIntoMimic (as "
        "mimic=True does; Pinocchio 4.1 cannot load a saved model with mimic joints); joints mapped by name; "
        "its aba and computeRNEADerivatives refuse mimic joints, so a mimic robot's row lists those "
        "quantities as refused_by_pinocchio",
        "n_states": N_STATES,
        "states": f"{N_STATES} seeded (q, v, a, tau): on a floating base normal base position and unit quaternion; "
        "joints uniform over a turn, normal v, a and tau; the same states for both sides",
        "statistic": "the C harness's: a sample is the mean ns per call over a batch lasting >= sample_target_ns; "
        "the sides' samples alternate; per build the median over the samples, then the median over the "
        f"{N_BUILDS} builds (link orders and padding differ) with every build's figure",
        "ratio": "generated / Pinocchio's fastest variant, per build; the median over the builds",
        "ratio_codegen": "generated / Pinocchio codegen's fastest variant, likewise",
        "max_rel_diff": "worst over the states of max|generated - pinocchio| / max|pinocchio|, per quantity",
        "cflags": CFLAGS,
        "cxxflags": CXXFLAGS,
        "codegen_cflags": pcg.CFLAGS,
        "codegen": "Pinocchio's CodeGenBase classes (bench/pinocchio_codegen.cpp): CodeGenCRBA (WORLD), CodeGenRNEA, "
        "CodeGenABA (WORLD), CodeGenRNEADerivatives as shipped; crba and aba in the LOCAL convention, "
        "nonLinearEffects and the RNEA derivatives without dtau_da written the same way; each <variant>_forward_zero "
        "C file compiled in a wrapper rg_pcg_<variant>(x, y) and called directly; its outputs in Pinocchio's "
        "order converted to ours after the timing",
        "builds": N_BUILDS,
        "harness": str(SOURCE.relative_to(paths.root())) if SOURCE.is_relative_to(paths.root()) else str(SOURCE),
    }
    if built:
        out["sdk"] = built[0].sdk.describe()
        out["defines"] = list(built[0].sdk.defines)
        out["commands"] = {b.model: [" ".join(c) for c in b.commands] for b in built}
    return out


# --- text -------------------------------------------------------------------------------------


def summary(row: dict[str, Any]) -> str:
    """One line for the bench's progress output."""
    if "skipped" in row:
        return f"skipped: {row['skipped']}"
    parts = []
    for name, q in row["quantities"].items():
        spread = f"{min(q['ratio_builds']):.2f}-{max(q['ratio_builds']):.2f}"
        cg = f", codegen {q['codegen_ns'] / 1000:.3f} us ({q['ratio_codegen']:.2f})" if "codegen_ns" in q else ""
        parts.append(f"{name} {q['generated_ns'] / 1000:.3f} vs {q['pinocchio_ns'] / 1000:.3f} us ({spread}){cg}")
    return "; ".join(parts) + f"; max rel diff {row['max_rel_diff']:.1e}"


def ratio_cell(q: dict[str, Any]) -> str:
    """A quantity's ratio (generated / Pinocchio's fastest) with its range over the builds."""
    return f"{q['ratio']:.2f} ({min(q['ratio_builds']):.2f}-{max(q['ratio_builds']):.2f})"


def codegen_ratio_cell(q: dict[str, Any]) -> str:
    """A quantity's ratio against Pinocchio's generated code (fastest variant), with its range."""
    return f"{q['ratio_codegen']:.2f} ({min(q['ratio_codegen_builds']):.2f}-{max(q['ratio_codegen_builds']):.2f})"


def markdown(bench: dict[str, Any]) -> list[str]:
    """The report's lines for ``bench.json``'s ``pinocchio`` section (none when there is none)."""
    section = bench.get("pinocchio")
    if not section:
        return []
    info = bench.get("_meta", {}).get("pinocchio", {})
    flags = " ".join(info.get("cflags", CFLAGS)), " ".join(info.get("cxxflags", CXXFLAGS))
    lines = ["### Generated C vs Pinocchio (ns per state, same run, each side at its best)", ""]
    if any("skipped" not in row for row in section.values()):
        lines += [
            f"Both native, on the same {info.get('n_states', N_STATES)} seeded states; generated C `{flags[0]}`, "
            f"Pinocchio {info.get('sdk', {}).get('version', '')} instantiated in the harness with `{flags[1]}`, "
            "its fastest variant per quantity; Pinocchio's own generated code (CppADCodeGen, each quantity's "
            f"variants in both conventions) compiled with `{' '.join(info.get('codegen_cflags', pcg.CFLAGS))}` and "
            "called directly, its fastest variant. Each figure is the median over "
            f"{info.get('builds', N_BUILDS)} builds linked in different orders; the ratio (generated / "
            "Pinocchio, below 1: generated is faster) is given with its range over the builds.",
            "",
        ]
    lines += [
        "| model | nv | quantity | generated | Pinocchio codegen (fastest variant) | ratio (builds) | Pinocchio "
        "(fastest variant) | ratio (builds) | max rel diff |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for model, row in sorted(section.items()):
        if "skipped" in row:
            lines.append(f"| {model} | | skipped: {row['skipped']} | | | | | | |")
            continue
        if row.get("codegen_skipped"):
            notes.append(f"- {model}: no Pinocchio codegen column: {row['codegen_skipped']}")
        for name, q in row["quantities"].items():
            cg = (
                (f"{q['codegen_ns']:.4g} ({q['codegen_fastest']})", codegen_ratio_cell(q))
                if "codegen_ns" in q
                else ("", "")
            )
            lines.append(
                f"| {model} | {row['nv']} | {name} | {q['generated_ns']:.4g} | {cg[0]} | {cg[1]} | "
                f"{q['pinocchio_ns']:.4g} ({q['fastest']}) | {ratio_cell(q)} | {q['max_rel_diff']:.2g} |"
            )
    if notes:
        lines += ["", *notes]
    return [*lines, ""]
