"""``roughgen deploy``: a self-contained Cortex-M4 project folder (generated C, runtime, port, app)."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from base import paths
from base.contract import LOOP_HEADER
from base.errors import RoughgenError
from base.owned import replaced
from codegen.contract_c import write_header
from codegen.generate import is_stale, read_manifest, tools
from codegen.layout import Port, split_step
from codegen.registry import load_model
from codegen.render import render
from codegen.targets import cortex_m4
from codegen.views import PortRef, c_real
from models.common.spec import ModelDef, Sampler, TargetTick

PORT_FILES = ("port.c", "startup.c", "mps2_an386.ld")
#: What the folder's own builds write (its Makefile, the CMake build, ``run-target``'s host build).
BUILD_PRODUCTS = ("build/*", "build-host/*", "app.elf")
#: Period of the demo loop on the target: generous, so printing each tick does not miss deadlines.
PERIOD_US = 5000


class DeployError(RoughgenError, RuntimeError):
    """The model is not generated, stale, or has no controller to run."""


def golden_vectors(
    mdef: ModelDef, n: int, seed: int = 2024, function: str | None = None
) -> tuple[str, list[dict[str, np.ndarray]]]:
    """``n`` seeded input sets for the model's first controller (or ``function``, one of its generated
    functions, from its sampler); tick 3 carries a NaN (guard check)."""
    if function is not None:
        if function not in mdef.samplers:
            known = ", ".join(sorted(mdef.samplers)) or "none"
            raise DeployError(f"model '{mdef.name}' has no input sampler for '{function}' (it has: {known})")
        sample: Sampler | None = mdef.samplers[function]
        name = ""
    elif mdef.controllers:
        sample, name = mdef.controllers[0].sample, mdef.controllers[0].name
    elif mdef.target_tick is not None:
        sample, name = mdef.target_tick.sample, ""
    else:
        sample = None
    if sample is None:
        raise DeployError(f"model '{mdef.name}' has no controller (or target tick) with an input sampler")
    rng = np.random.default_rng(seed)
    vecs = [{k: np.array(v, dtype=float) for k, v in sample(rng).items()} for _ in range(n)]
    if n > 3:
        vecs[3][next(iter(vecs[3]))].flat[0] = np.nan
    return name, vecs


@dataclass(frozen=True)
class AppPort(PortRef):
    """A step port of the demo app: the port and its column offset in a golden row."""

    offset: int = 0


def _ctrl_context(manifest: dict, ctrl: str) -> dict:
    meta = manifest["controllers"][ctrl]
    fn = manifest["functions"][meta["function"]]
    ins = [Port.from_json(p) for p in fn["inputs"]]
    outs = [Port.from_json(p) for p in fn["outputs"]]
    step_in, step_out, _ = split_step(ins, outs, meta["memory"])
    c_name = fn["c_name"]
    return _app_context(
        step_in,
        step_out,
        decl=f"static {c_name}_mem mem_;",
        in_type=f"{c_name}_step_in",
        out_type=f"{c_name}_step_out",
        call=f"{c_name}_step(&mem_, &in, &out)",
        init=f"{c_name}_init(&mem_);",
        what=f"{c_name}_step()",
        header="",
    )


def _function_context(manifest: dict, function: str) -> dict:
    """The app context of one generated function, called once per golden vector."""
    fn = manifest["functions"].get(function)
    if fn is None:
        raise DeployError(f"generated/{manifest['model']} has no function '{function}'")
    c_name = fn["c_name"]
    return _app_context(
        [Port.from_json(p) for p in fn["inputs"]],
        [Port.from_json(p) for p in fn["outputs"]],
        decl="",
        in_type=f"{c_name}_in",
        out_type=f"{c_name}_out",
        call=f"{c_name}(&in, &out)",
        init="",
        what=f"{c_name}()",
        header="",
    )


def _tick_context(model: str, tick: TargetTick) -> dict:
    """The app context of a hand-written tick (its ports are plain vectors)."""
    ins = [Port(n, size, 1, size) for n, size in tick.inputs]
    outs = [Port(n, size, 1, size) for n, size in tick.outputs]
    probe = None
    if tick.probe is not None:
        fn = f"{model}_{tick.probe.function}"
        probe = AppProbe(f"(void){fn}(&in, &probe_)", f"static {fn}_out probe_;", tick.probe.what)
    return _app_context(
        ins,
        outs,
        decl="",
        in_type=tick.in_type,
        out_type=tick.out_type,
        call=f"{tick.step}(&in, &out)",
        init=f"{tick.reset}();" if tick.reset else "",
        what=f"{tick.step}()",
        header=tick.header,
        probe=probe,
        counters=tuple((c, f"out.{c}") for c in tick.counters),
        parts=tick.parts,
    )


@dataclass(frozen=True)
class AppProbe:
    """The probe's C in the app: its call over ``in``, the declaration of what it writes, its name."""

    call: str
    decl: str
    what: str


def _app_context(
    step_in: list[Port],
    step_out: list[Port],
    probe: AppProbe | None = None,
    counters: tuple[tuple[str, str], ...] = (),
    parts: tuple[tuple[str, str], ...] = (),
    **code: str,
) -> dict:
    offsets = np.cumsum([0] + [p.size for p in step_in])
    return {
        "inputs": [AppPort(p, int(o)) for p, o in zip(step_in, offsets, strict=False)],
        "outputs": [AppPort(p) for p in step_out],
        "width": int(offsets[-1]),
        "probe": probe,
        "counters": counters,
        "parts": parts,
        **code,
    }


def deploy(
    model: str,
    out: str | Path,
    precision: str = "single",
    n_vectors: int = 20,
    force: bool = False,
    replay: list[dict[str, np.ndarray]] | None = None,
    mdef: ModelDef | None = None,
    function: str | None = None,
) -> Path:
    """Write the project folder at ``out``, staged and swapped in (:mod:`base.owned`): a folder that
    exists is replaced only if it is empty or an earlier deploy's, unedited (``force``: edited too).
    ``function``: the app calls this generated function on its golden vectors instead of the step.

    ``replay``: logged inputs of consecutive ticks of a run, which the app runs in order after the
    ``n_vectors`` golden vectors, from a fresh start (the tick's ``init`` again). ``mdef``: the model,
    if the caller has built it already."""
    why = is_stale(model)
    if why is not None:
        raise DeployError(f"generated/{model} is not up to date ({why}): run `roughgen generate {model}`")
    manifest = read_manifest(model)
    assert manifest is not None

    if mdef is None:
        mdef = load_model(model)  # built once: building the biped's takes seconds
    if function is not None and replay:
        raise DeployError(f"replayed ticks are the step's inputs, not {function}'s: give one or the other")
    ctrl, vecs = golden_vectors(mdef, n_vectors, function=function)
    if function is not None:
        c = _function_context(manifest, function)
    elif ctrl:
        c = _ctrl_context(manifest, ctrl)
    else:
        tick = mdef.target_tick
        assert tick is not None
        c = _tick_context(model, tick)
    macro = model.upper()
    replay = list(replay or [])
    for k, vec in enumerate(replay):
        for p in c["inputs"]:
            got = np.shape(vec[p.name]) if p.name in vec else None
            if got is None or int(np.prod(got)) != p.size:
                raise DeployError(f"replayed tick {k}: input '{p.name}' has shape {got}, the tick takes {p.size}")
    rows = [[c_real(v, macro) for p in c["inputs"] for v in np.ravel(vec[p.name])] for vec in [*vecs, *replay]]
    out = Path(out)
    how = "give a new or empty folder for --out"
    with replaced(out, "deploy", force=force, how=how, products=BUILD_PRODUCTS) as tmp:
        shutil.copytree(paths.generated_dir() / model, tmp / "generated", ignore=shutil.ignore_patterns("*.json"))
        shutil.copy(paths.generated_dir() / model / "manifest.json", tmp / "manifest.json")
        (tmp / "runtime").mkdir()
        for f in ("rg_loop.c", "rg_loop.h"):
            shutil.copy(paths.runtime_c_dir() / f, tmp / "runtime" / f)
        write_header(tmp / "runtime", LOOP_HEADER)
        (tmp / "port").mkdir()
        for f in PORT_FILES:
            shutil.copy(paths.runtime_c_dir() / "cortex_m4" / f, tmp / "port" / f)
        (tmp / "app").mkdir()
        ctx = {
            "model": model,
            "tools": tools(),
            "precision": precision,
            "c": c,
            "cflags": cortex_m4.APP_CFLAGS,
            "ldflags": cortex_m4.LDFLAGS,
            "qemu": [cortex_m4.QEMU, *cortex_m4.QEMU_ARGS],
        }
        (tmp / "app" / "main.c").write_text(render("cortex_m4/main.c.jinja", **ctx))
        (tmp / "app" / "golden.h").write_text(
            render(
                "cortex_m4/golden.h.jinja",
                **ctx,
                n=len(rows),
                n_cold=len(vecs),
                width=c["width"],
                rows=rows,
                period_us=PERIOD_US,
            )
        )
        (tmp / "Makefile").write_text(render("cortex_m4/Makefile.jinja", **ctx))
        (tmp / "CMakeLists.txt").write_text(render("cortex_m4/CMakeLists.txt.jinja", **ctx))
    return out
