"""``roughgen deploy``: a self-contained Cortex-M4 project folder (generated C, runtime, port, app)."""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from codegen import paths
from codegen.generate import is_stale, read_manifest, tools
from codegen.render import render

PORT_FILES = ("port.c", "startup.c", "mps2_an386.ld")
#: Period of the demo loop on the target: generous, so printing each tick does not miss deadlines.
PERIOD_US = 5000


class DeployError(RuntimeError):
    """The model is not generated, stale, or has no controller to run."""


def _lit(x: float, macro: str) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return f"{macro}_LIT({float(x)!r})" if ("." in repr(float(x)) or "e" in repr(float(x))) else f"{x}.0"


def golden_vectors(model: str, n: int, seed: int = 2024) -> tuple[str, list[dict[str, np.ndarray]]]:
    """``n`` seeded input sets for the model's first controller; tick 3 carries a NaN (guard check)."""
    from models import load_model

    mdef = load_model(model)
    if not mdef.controllers or mdef.controllers[0].sample is None:
        raise DeployError(f"model '{model}' has no controller with an input sampler")
    ctrl = mdef.controllers[0]
    rng = np.random.default_rng(seed)
    assert ctrl.sample is not None
    vecs = [ctrl.sample(rng) for _ in range(n)]
    if n > 3:
        first = next(iter(vecs[3]))
        vecs[3][first] = np.array(vecs[3][first], dtype=float)
        vecs[3][first].flat[0] = np.nan
    return ctrl.name, vecs


def _ctrl_context(model: str, manifest: dict, ctrl: str) -> dict:
    from codegen.views import PortView

    meta = manifest["controllers"][ctrl]
    fn = manifest["functions"][meta["function"]]
    mem_in, mem_out = set(meta["memory"]), set(meta["memory"].values())

    def view(p: dict, offset: int = 0) -> dict:
        r, c = p["shape"]
        decl = f"x[{r}][{c}];" if r > 1 and c > 1 else ("x;" if r * c == 1 else f"x[{r * c}];")
        pv = PortView(p["name"], decl, r * c)
        return {"name": p["name"], "size": r * c, "offset": offset, "ptr": pv.ptr}

    inputs, off = [], 0
    for p in fn["inputs"]:
        if p["name"] in mem_in:
            continue
        inputs.append(view(p, off))
        off += p["shape"][0] * p["shape"][1]
    outputs = [view(p) for p in fn["outputs"] if p["name"] not in mem_out]
    return {"c_name": fn["c_name"], "inputs": inputs, "outputs": outputs, "width": off}


def deploy(model: str, out: str | Path, precision: str = "single", n_vectors: int = 20) -> Path:
    """Write the project folder at ``out`` atomically (replacing what was there)."""
    why = is_stale(model)
    if why is not None:
        raise DeployError(f"generated/{model} is not up to date ({why}): run `roughgen generate {model}`")
    manifest = read_manifest(model)
    assert manifest is not None
    ctrl, vecs = golden_vectors(model, n_vectors)
    c = _ctrl_context(model, manifest, ctrl)
    macro = model.upper()
    rows = [[_lit(v, macro) for p in c["inputs"] for v in np.ravel(vec[p["name"]])] for vec in vecs]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".deploy-", dir=out.parent))
    try:
        shutil.copytree(paths.generated_dir() / model, tmp / "generated", ignore=shutil.ignore_patterns("*.json"))
        shutil.copy(paths.generated_dir() / model / "manifest.json", tmp / "manifest.json")
        (tmp / "runtime").mkdir()
        for f in ("rg_loop.c", "rg_loop.h"):
            shutil.copy(paths.runtime_c_dir() / f, tmp / "runtime" / f)
        (tmp / "port").mkdir()
        for f in PORT_FILES:
            shutil.copy(paths.runtime_c_dir() / "cortex_m4" / f, tmp / "port" / f)
        (tmp / "app").mkdir()
        ctx = {"model": model, "tools": tools(), "precision": precision, "c": c}
        (tmp / "app" / "main.c").write_text(render("cortex_m4/main.c.jinja", **ctx))
        (tmp / "app" / "golden.h").write_text(
            render("cortex_m4/golden.h.jinja", **ctx, n=len(rows), width=c["width"], rows=rows, period_us=PERIOD_US)
        )
        (tmp / "Makefile").write_text(render("cortex_m4/Makefile.jinja", **ctx))
        (tmp / "CMakeLists.txt").write_text(render("cortex_m4/CMakeLists.txt.jinja", **ctx))
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
