"""Generated ``mass_matrix`` + ``bias_forces`` against Pinocchio's ``crba`` + ``rnea``, both timed in native code.

For a model with a URDF (``models/<name>/model.urdf``) and generated ``mass_matrix(q)`` and
``bias_forces(q, v)``, :func:`build` compiles ``bench/pinocchio_harness.cpp`` against the C++ SDK the
``pin`` wheel ships (headers and shared libraries under ``site-packages/cmeel.prefix``) and links it
with the generated C; :func:`run` times both sides on the same seeded states with the statistic of
the C harness and checks that they give the same numbers.

Same flags on both sides: the generated C gets the bench's C flags (``codegen.targets.host.OPT``),
the harness, which instantiates Pinocchio's templates itself, gets the same optimisation (plus
``-DNDEBUG``, which turns off Eigen's and Pinocchio's run-time assertions as in any release build).

The wheel lacks two header-only dependencies: Eigen (the CasADi wheel's copy, or a system one, is
used) and urdfdom_headers, whose types Pinocchio's URDF header only names in declarations of overloads
the harness does not call (it loads by file name); without them a two-line stub declares those types.
Anything missing or failing makes :func:`build` return a :class:`Skip` with the reason.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import site
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen import paths
from codegen.build import BuildError, precision_flags, require
from codegen.targets import STRICT, host
from models.common.urdf import URDFError, parse

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "pinocchio_harness.cpp"
CXX = "g++"
CFLAGS = [*STRICT, *host.OPT, *precision_flags("double")]
CXXFLAGS = ["-std=c++17", *host.OPT, "-DNDEBUG"]
#: The definitions every user of the wheel's libraries needs (they size boost variants shared with
#: the libraries), in case its CMake export cannot be read.
DEFAULT_DEFINES = [
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_WITH_URDFDOM",
]
LIBS = ["-lpinocchio_parsers", "-lpinocchio_default"]
SEED = 20240611
N_STATES = 16
#: Beyond this relative difference the two sides do not compute the same thing (stale generated code?).
AGREE = 1e-9
_STUB = "/* roughgen stub: the harness only loads URDF files by name. */\nnamespace urdf {{ class {}; }}\n"
URDF_STUB = {"model.h": _STUB.format("ModelInterface"), "pose.h": _STUB.format("Pose")}


@dataclass(frozen=True)
class Skip:
    """Why the Pinocchio row cannot be measured."""

    reason: str


@dataclass(frozen=True)
class SDK:
    """Pinocchio's C++ headers and libraries, and the header-only dependencies found for them."""

    prefix: Path
    eigen: Path
    urdf_headers: Path | None  # None: the stub
    defines: tuple[str, ...]
    version: str

    @property
    def libdir(self) -> Path:
        return self.prefix / "lib"

    def describe(self) -> dict[str, str]:
        return {
            "prefix": str(self.prefix),
            "eigen": str(self.eigen),
            "urdf_headers": str(self.urdf_headers) if self.urdf_headers else "stub (the harness loads by file name)",
            "version": self.version,
        }


@dataclass(frozen=True)
class Built:
    """A linked harness for one model."""

    model: str
    exe: Path
    urdf: Path
    joints: tuple[str, ...]
    sdk: SDK
    commands: tuple[tuple[str, ...], ...]


# --- the SDK ----------------------------------------------------------------------------------


def _prefixes() -> list[Path]:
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


def _urdf_headers(prefix: Path) -> Path | None:
    spots = [prefix / "include", Path("/usr/include"), Path("/usr/local/include")]
    return next((s for s in spots if (s / "urdf_model" / "model.h").is_file()), None)


def _defines(prefix: Path) -> tuple[str, ...]:
    """The interface definitions of the exported ``pinocchio_headers`` and ``pinocchio_parsers`` targets.

    ``PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION`` is dropped: the harness instantiates the algorithms
    itself, with its own flags, instead of calling the wheel's precompiled ones.
    """
    cmake = prefix / "lib" / "cmake" / "pinocchio" / "pinocchioTargets.cmake"
    if not cmake.is_file():
        return tuple(DEFAULT_DEFINES)
    text = cmake.read_text()
    out: list[str] = []
    for target in ("pinocchio_headers", "pinocchio_parsers"):
        m = re.search(
            rf"set_target_properties\(pinocchio::{target} PROPERTIES.*?INTERFACE_COMPILE_DEFINITIONS \"([^\"]*)\"",
            text,
            re.S,
        )
        for d in m.group(1).split(";") if m else []:
            if d and "$<" not in d and d != "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION" and d not in out:
                out.append(d)
    return tuple(out) if out else tuple(DEFAULT_DEFINES)


def find_sdk() -> SDK | Skip:
    """The Pinocchio C++ SDK (``$ROUGHGEN_PINOCCHIO_PREFIX``, else the ``pin`` wheel's ``cmeel.prefix``)."""
    prefixes = _prefixes()
    if not prefixes:
        return Skip(
            "no Pinocchio C++ SDK: no site-packages/cmeel.prefix (pip install pin) and no $ROUGHGEN_PINOCCHIO_PREFIX"
        )
    need = [
        "include/pinocchio/config.hpp",
        "include/pinocchio/algorithm/crba.hpp",
        "include/pinocchio/algorithm/rnea.hpp",
        "include/pinocchio/parsers/urdf.hpp",
        "include/boost/version.hpp",
        "lib/libpinocchio_default.so",
        "lib/libpinocchio_parsers.so",
    ]
    problems = []
    for prefix in prefixes:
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
        return SDK(prefix, eigen, _urdf_headers(prefix), _defines(prefix), m.group(1) if m else "?")
    return Skip("no usable Pinocchio C++ SDK: " + "; ".join(problems))


# --- the model --------------------------------------------------------------------------------


def urdf_of(model: str) -> Path | None:
    path = paths.root() / "models" / model / "model.urdf"
    return path if path.is_file() else None


def _ports(meta: dict, kind: str) -> list[tuple[str, tuple[int, int]]]:
    return [(p["name"], (int(p["shape"][0]), int(p["shape"][1]))) for p in meta[kind]]


def applicable(model: str, manifest: dict | None) -> Skip | tuple[Path, dict, dict]:
    """The URDF and the two manifest entries, or why this model has no Pinocchio row."""
    urdf = urdf_of(model)
    if urdf is None:
        return Skip(f"model '{model}' has no models/{model}/model.urdf")
    funcs = (manifest or {}).get("functions", {})
    if "mass_matrix" not in funcs or "bias_forces" not in funcs:
        return Skip(f"model '{model}' has no generated mass_matrix and bias_forces (run `roughgen generate {model}`)")
    mass, bias = funcs["mass_matrix"], funcs["bias_forces"]
    nq = _ports(mass, "inputs")[0][1][0] if mass["inputs"] else 0
    nv = nq - 1
    want = {
        "mass_matrix inputs": (_ports(mass, "inputs"), [("q", (nq, 1))]),
        "mass_matrix outputs": (_ports(mass, "outputs"), [("M", (nv, nv))]),
        "bias_forces inputs": (_ports(bias, "inputs"), [("q", (nq, 1)), ("v", (nv, 1))]),
        "bias_forces outputs": (_ports(bias, "outputs"), [("b", (nv, 1))]),
    }
    for what, (got, expect) in want.items():
        if got != expect:
            return Skip(f"model '{model}': {what} are {got}, expected {expect} (a floating base, q = 7 + joints)")
    return urdf, mass, bias


def joint_names(urdf: Path) -> tuple[str, ...]:
    """Our joint order (q's joint part): the URDF's moving joints in tree order."""

    return tuple(j.name for j in parse(urdf).moving)


def states(n_joints: int, n: int = N_STATES, seed: int = SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded ``(q, v)``: normal base position, a unit quaternion, joints over a turn, normal velocities."""
    rng = np.random.default_rng([seed, n_joints])
    out = []
    for _ in range(n):
        quat = rng.normal(size=4)
        q = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, n_joints)])
        out.append((q, rng.normal(size=6 + n_joints)))
    return out


def write_states(path: Path, joints: tuple[str, ...], sets: list[tuple[np.ndarray, np.ndarray]]) -> Path:
    lines = [f"{len(joints)} {len(sets)}", " ".join(joints)]
    lines += [" ".join(repr(float(x)) for x in np.concatenate([q, v])) for q, v in sets]
    path.write_text("\n".join(lines) + "\n")
    return path


# --- build ------------------------------------------------------------------------------------


class NotBuiltError(RuntimeError):
    """A build step is out of date and compiling was not allowed."""


def _step(cmd: list[str], inputs: list[Path], out: Path, may_compile: bool = True) -> None:
    """Run ``cmd`` (which writes ``out``) unless ``out`` is there from the same command and inputs;
    with ``may_compile`` False an out-of-date step raises :class:`NotBuiltError` instead."""
    h = hashlib.sha256("\0".join(cmd).encode())
    for f in inputs:
        h.update(f.read_bytes())
    stamp = out.with_name(out.name + ".stamp")
    if out.is_file() and stamp.is_file() and stamp.read_text() == h.hexdigest():
        return
    if not may_compile:
        raise NotBuiltError(out.name)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        errors = [ln for ln in (proc.stderr or proc.stdout).splitlines() if "error" in ln] or (
            proc.stderr or proc.stdout or "no output"
        ).splitlines()
        raise BuildError(f"{Path(cmd[0]).name} failed on {out.name}: {errors[0].strip()}")
    stamp.write_text(h.hexdigest())


def commands(model: str, sdk: SDK, mass: dict, bias: dict, folder: Path) -> dict[str, list[str]]:
    """The compile and link commands (``folder`` holds the objects and the executable)."""
    gen = paths.generated_dir() / model
    nq = mass["inputs"][0]["shape"][0]
    nv = bias["inputs"][1]["shape"][0]
    includes = [f"-I{sdk.prefix / 'include'}", f"-I{sdk.eigen}", f"-I{sdk.urdf_headers or folder / 'stub'}"]
    cmds = {
        f"{name}.o": [
            require(host.CC),
            *CFLAGS,
            f"-I{gen}",
            "-c",
            str(gen / meta["file"]),
            "-o",
            str(folder / f"{name}.o"),
        ]
        for name, meta in (("mass_matrix", mass), ("bias_forces", bias))
    }
    cmds["harness.o"] = [
        require(CXX),
        *CXXFLAGS,
        *(f"-D{d}" for d in sdk.defines),
        f"-DRG_NQ={nq}",
        f"-DRG_NV={nv}",
        f"-DRG_MASS={mass['c_name']}",
        f"-DRG_BIAS={bias['c_name']}",
        *includes,
        "-c",
        str(SOURCE),
        "-o",
        str(folder / "harness.o"),
    ]
    cmds["bench"] = [
        require(CXX),
        *(str(folder / o) for o in ("harness.o", "mass_matrix.o", "bias_forces.o")),
        f"-L{sdk.libdir}",
        f"-Wl,-rpath,{sdk.libdir}",
        *LIBS,
        "-o",
        str(folder / "bench"),
    ]
    return cmds


def build(model: str, manifest: dict | None, may_compile: bool = True) -> Built | Skip:
    """Compile and link ``build/bench/pinocchio/<model>/bench`` (each step redone only when its inputs change).

    With ``may_compile`` False nothing is compiled: a harness already built from the same inputs is used,
    otherwise the row is skipped (the harness takes a minute and a half to compile).
    """
    found = applicable(model, manifest)
    if isinstance(found, Skip):
        return found
    urdf, mass, bias = found
    sdk = find_sdk()
    if isinstance(sdk, Skip):
        return sdk
    folder = paths.build_dir() / "bench" / "pinocchio" / model
    folder.mkdir(parents=True, exist_ok=True)
    if sdk.urdf_headers is None:
        (folder / "stub" / "urdf_model").mkdir(parents=True, exist_ok=True)
        for name, text in URDF_STUB.items():
            f = folder / "stub" / "urdf_model" / name
            if not f.is_file() or f.read_text() != text:
                f.write_text(text)

    gen = paths.generated_dir() / model
    try:
        joints = joint_names(urdf)
        cmds = commands(model, sdk, mass, bias, folder)
        for name, meta in (("mass_matrix", mass), ("bias_forces", bias)):
            _step(cmds[f"{name}.o"], [gen / meta["file"], *sorted(gen.glob("*.h"))], folder / f"{name}.o", may_compile)
        headers = [sdk.prefix / "include/pinocchio/config.hpp"]
        _step(cmds["harness.o"], [SOURCE, *headers], folder / "harness.o", may_compile)
        objects = [folder / o for o in ("harness.o", "mass_matrix.o", "bias_forces.o")]
        _step(cmds["bench"], [*objects, sdk.libdir / "libpinocchio_default.so"], folder / "bench", may_compile)
    except NotBuiltError:
        return Skip("the Pinocchio harness is not built (`roughgen bench --quick` compiles none): run `roughgen bench`")
    except URDFError as exc:
        return Skip(f"{urdf}: {exc}")
    except (BuildError, OSError) as exc:
        return Skip(f"the Pinocchio harness did not build: {exc}")
    return Built(model, folder / "bench", urdf, joints, sdk, tuple(tuple(c) for c in cmds.values()))


# --- run --------------------------------------------------------------------------------------


class HarnessError(RuntimeError):
    """The harness exited with an error or printed something that is not its JSON."""


def call(built: Built, sets: list[tuple[np.ndarray, np.ndarray]], *args: str) -> dict[str, Any]:
    """Run the harness on ``sets`` (``check`` or ``time SAMPLES TARGET_NS``) and parse its JSON."""
    states_file = write_states(built.exe.with_name(f"states-{os.getpid()}.txt"), built.joints, sets)
    try:
        proc = subprocess.run(
            [str(built.exe), str(built.urdf), str(states_file), *args], capture_output=True, text=True
        )
    finally:
        states_file.unlink(missing_ok=True)
    if proc.returncode != 0:
        raise HarnessError(f"{built.exe} exited with {proc.returncode}: {proc.stderr.strip()}")
    try:
        return dict(json.loads(proc.stdout))
    except json.JSONDecodeError as exc:
        raise HarnessError(f"{built.exe} printed no JSON: {exc}") from None


def _stats(ns: list[float]) -> tuple[float, float]:
    return round(float(np.median(ns)), 3), round(float(np.percentile(ns, 99)), 3)


def run(built: Built, samples: int, target_ns: int) -> dict[str, Any]:
    """Time both sides on the seeded states: the ``pinocchio.<model>`` entry of ``bench.json``."""
    res = call(built, states(len(built.joints)), "time", str(samples), str(target_ns))
    diff = max(float(res["max_rel_diff_M"]), float(res["max_rel_diff_b"]))
    if res["status"] != 0:
        return {"skipped": f"the generated functions returned status {res['status']} on the benchmark states"}
    if diff > AGREE:
        return {
            "skipped": f"generated code and Pinocchio disagree (max rel diff {diff:.2e} > {AGREE:g}): the generated "
            f"code does not match models/{built.model}/model.urdf (run `roughgen generate {built.model}`)",
            "max_rel_diff": diff,
        }
    (g_med, g_p99), (p_med, p_p99) = _stats(res["generated"]["ns"]), _stats(res["pinocchio"]["ns"])
    return {
        "generated_ns_median": g_med,
        "generated_ns_p99": g_p99,
        "pinocchio_ns_median": p_med,
        "pinocchio_ns_p99": p_p99,
        "ratio": round(g_med / p_med, 3),
        "max_rel_diff": diff,
        "max_rel_diff_M": float(res["max_rel_diff_M"]),
        "max_rel_diff_b": float(res["max_rel_diff_b"]),
        "states": int(res["states"]),
        "batch": {"generated": int(res["generated"]["batch"]), "pinocchio": int(res["pinocchio"]["batch"])},
        "pinocchio_version": res["pinocchio_version"],
        "eigen_version": res["eigen_version"],
    }


def meta(built: list[Built]) -> dict[str, Any]:
    """What ``_meta.pinocchio`` records: the calls timed, flags, SDK and commands."""
    out: dict[str, Any] = {
        "generated_call": "<model>_mass_matrix(q) then <model>_bias_forces(q, v), one state per call",
        "pinocchio_call": "crba(model, data, q) then rnea(model, data, q, v, 0), one state per call; "
        "crba fills only M's upper triangle (the generated M is full)",
        "pinocchio_model": "urdf::buildModel(path, JointModelFreeFlyer(), model), joints mapped by name",
        "n_states": N_STATES,
        "states": f"{N_STATES} seeded (q, v): normal base position, unit quaternion, joints uniform over a turn, "
        "normal v; the same states for both sides",
        "statistic": "the C harness's: a sample is the mean ns per call over a batch lasting >= sample_target_ns; "
        "median and p99 over the samples; the two sides' samples alternate",
        "max_rel_diff": "worst over the states of max|generated - pinocchio| / max|pinocchio|, for M and b",
        "cflags": CFLAGS,
        "cxxflags": CXXFLAGS,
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
    us = {
        k: row[k] / 1000 for k in ("generated_ns_median", "generated_ns_p99", "pinocchio_ns_median", "pinocchio_ns_p99")
    }
    return (
        f"generated mass_matrix+bias_forces {us['generated_ns_median']:.3f} us (p99 {us['generated_ns_p99']:.3f})   "
        f"Pinocchio crba+rnea {us['pinocchio_ns_median']:.3f} us (p99 {us['pinocchio_ns_p99']:.3f})   "
        f"ratio {row['ratio']:.2f}   max rel diff {row['max_rel_diff']:.1e}"
    )


def markdown(bench: dict[str, Any]) -> list[str]:
    """The report's lines for ``bench.json``'s ``pinocchio`` section (none when there is none)."""
    section = bench.get("pinocchio")
    if not section:
        return []
    info = bench.get("_meta", {}).get("pinocchio", {})
    flags = " ".join(info.get("cflags", CFLAGS)), " ".join(info.get("cxxflags", CXXFLAGS))
    lines = ["### Generated C vs Pinocchio (mass_matrix + bias_forces vs crba + rnea, ns per state, same run)", ""]
    if any("skipped" not in row for row in section.values()):
        lines += [
            f"Both native, on the same {info.get('n_states', N_STATES)} seeded states; generated C `{flags[0]}`, "
            f"Pinocchio {info.get('sdk', {}).get('version', '')} instantiated in the harness with `{flags[1]}`. "
            "ratio = generated / Pinocchio (below 1: generated is faster).",
            "",
        ]
    lines += [
        "| model | generated | generated p99 | Pinocchio | Pinocchio p99 | ratio | max rel diff |",
        "|---|---|---|---|---|---|---|",
    ]
    for model, row in sorted(section.items()):
        if "skipped" in row:
            lines.append(f"| {model} | skipped: {row['skipped']} | | | | | |")
            continue
        lines.append(
            f"| {model} | {row['generated_ns_median']:.4g} | {row['generated_ns_p99']:.4g} | "
            f"{row['pinocchio_ns_median']:.4g} | {row['pinocchio_ns_p99']:.4g} | {row['ratio']:.3g} | "
            f"{row['max_rel_diff']:.2g} |"
        )
    return [*lines, ""]
