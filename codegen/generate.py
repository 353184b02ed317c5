"""Generation: models -> ``generated/<model>/``, deterministic, atomic and incremental."""

from __future__ import annotations

import ast
import functools
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from base import paths
from base.contract import RUNTIME_PARTS, header_view, status_view
from base.owned import OwnershipError, Swap, check_replaceable, foreign_files
from codegen.contract_c import render_header
from codegen.registry import load_model
from codegen.render import render, template_files
from codegen.versions import tools
from codegen.views import model_views, statuses
from models.common.declare import ModelError
from models.common.spec import ModelDef

#: The generator's entry module: it and every ``codegen`` module it imports, however deeply, are what
#: the generator is (:func:`generator_files`).
GENERATOR_ENTRY = "generate.py"
MANIFEST = "manifest.json"
#: Why a model is stale when what it is built from changed (its C may still be the same).
SOURCES_CHANGED = "model sources, generator or tool versions changed"

Progress = Callable[[str], None]


#: roughgen's own packages whose modules an import graph follows (the layers a model or the generator
#: may import, and the public model API ``roughgen`` re-exports from them).
_PACKAGES = ("base", "models", "codegen", "roughgen")


def _module_file(name: str, base_dir: Path) -> list[Path]:
    rel = Path(*name.split("."))
    return [base_dir / rel.with_suffix(".py"), base_dir / rel / "__init__.py"]


@functools.cache
def _imported(path: Path, mtime: int, install: Path) -> tuple[Path, ...]:
    """The candidate files of the modules ``path`` imports (read once per version of the file: every
    staleness check asks again)."""
    todo: list[Path] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level > 0:  # within the file's own package
            up = path.parent.parents[node.level - 2] if node.level > 1 else path.parent
            mods = [node.module or "", *(f"{node.module}.{a.name}" if node.module else a.name for a in node.names)]
            todo += [f for m in mods if m for f in _module_file(m, up)]
            continue
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] in _PACKAGES:
                todo += [install / parts[0] / "__init__.py", *_module_file(name, install)]
    return tuple(todo)


def import_closure(entries: list[Path]) -> list[Path]:
    """``entries`` and every module of roughgen's own packages (and of the entries' own folders, by
    relative import) they import, transitively, read from their import statements: what Python runs
    when it imports them, without a list to keep."""
    install = paths.install_root()
    seen: set[Path] = set()
    todo = list(entries)
    while todo:
        path = todo.pop()
        if path in seen or not path.is_file():
            continue
        seen.add(path)
        todo += _imported(path, path.stat().st_mtime_ns, install)
        if path.name != "__init__.py":
            todo.append(path.parent / "__init__.py")
    return sorted(seen)


def generator_files() -> list[Path]:
    """``codegen/generate.py`` and every module of roughgen it imports, transitively."""
    return import_closure([paths.install_root() / "codegen" / GENERATOR_ENTRY])


def model_sources(name: str, runtime_parts: tuple[str, ...] | None = None) -> list[Path]:
    """Files a model is built from: its folder in the project, the modules of roughgen its Python imports
    (a URDF model: the URDF model builder's), and the C of the runtime parts it ships (``runtime_parts``,
    else those its manifest lists)."""
    own = paths.project().models / name
    files = [p for p in own.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    entries = [p for p in files if p.suffix == ".py"] or [paths.install_root() / "models" / "common" / "urdf_model.py"]
    if runtime_parts is None:
        runtime_parts = tuple(((read_manifest(name) or {}).get("contract") or {}).get("runtime_parts", ()))
    shared = paths.runtime_c_dir() / "shared"
    parts = [shared / f for part in runtime_parts if part in RUNTIME_PARTS for f in RUNTIME_PARTS[part].files]
    return sorted({*files, *import_closure(entries), *parts})


def _label(p: Path) -> str:
    """A source's name in the hash: relative to the project, else to the installation (never absolute)."""
    for base in (paths.root(), paths.install_root()):
        if p.is_relative_to(base):
            return str(p.relative_to(base))
    raise ValueError(f"{p} is neither in the project nor in roughgen")


def source_hash(name: str, runtime_parts: tuple[str, ...] | None = None) -> str:
    """SHA-256 over the model's sources, the generator and its templates, and tool versions."""
    h = hashlib.sha256()
    h.update(json.dumps(tools(), sort_keys=True).encode())
    # in the order of the labels, so that where the project and roughgen sit changes nothing
    files = {*model_sources(name, runtime_parts), *generator_files(), *template_files()}
    for p in sorted(files, key=lambda p: Path(_label(p)).parts):
        h.update(_label(p).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class ModelReport:
    """What one generation run did to one model, for the user to review."""

    name: str
    status: str  # "up to date", "generated", "stale"
    changes: list[tuple[str, str, int | None, int | None]] = field(default_factory=list)
    lost: list[str] = field(default_factory=list)  # files of the old folder not roughgen's (``--force``)

    def lines(self) -> list[str]:
        out = [f"{self.name}: {self.status}"]
        for fn, kind, before, after in self.changes:
            if kind == "new":
                out.append(f"  new        {fn:<20} ops {after}")
            elif kind == "removed":
                out.append(f"  removed    {fn:<20} ops {before}")
            else:
                out.append(f"  {kind:<10} {fn:<20} ops {before} -> {after}")
        out += [f"  replaced   {f} (not as roughgen wrote it: --force)" for f in self.lost]
        return out


def read_manifest(name: str) -> dict | None:
    path = paths.generated_dir() / name / MANIFEST
    if not path.is_file():
        return None
    try:
        data: dict = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return data


def is_stale(name: str) -> str | None:
    """Why ``generated/<name>`` does not match its sources, or ``None`` when it does."""
    manifest = read_manifest(name)
    if manifest is None:
        return "not generated yet"
    if manifest.get("source_hash") != source_hash(name):
        return SOURCES_CHANGED
    folder = paths.generated_dir() / name
    other, edited = foreign_files(folder, MANIFEST) or ([], [])  # the manifest is the folder's marker
    missing = [f for f in manifest.get("files", {}) if not (folder / f).is_file()]
    if missing or edited:
        return f"{sorted(missing + edited)[0]} is missing or was edited"
    if other:
        return f"unexpected files: {', '.join(other)}"
    return None


def render_model(name: str, progress: Progress) -> tuple[dict[str, str], dict]:
    """Build the model and render all its files (in memory); returns files and manifest."""

    progress(f"{name}: building the symbolic model")
    model = load_model(name)
    return render_def(model, source_hash(name, model.runtime_parts), progress)


def render_def(model: ModelDef, digest: str, progress: Progress) -> tuple[dict[str, str], dict]:
    """Render every file of ``model`` (in memory); returns files and manifest."""
    name = model.name
    ctx, fn_views = model_views(model, digest, tools(), progress)
    files: dict[str, str] = {
        f"{name}_real.h": render("real.h.jinja", **ctx, file=f"{name}_real.h", template="real.h.jinja"),
        f"{name}.h": render("model.h.jinja", **ctx, file=f"{name}.h", template="model.h.jinja"),
    }
    functions = {}
    for fv in fn_views:
        fname = f"{fv.f.c_name}.c"
        files[fname] = render(
            "function.c.jinja",
            **ctx,
            file=fname,
            template="function.c.jinja",
            f=fv.f,
            c=fv.c,
            kernel=fv.kernel,
            entry=fv.entry,
        )
        body = files[fname].split("*/\n", 1)[1]  # the file without its header (which holds the model hash)
        functions[fv.name] = {**fv.meta, "file": fname, "hash": _sha(body + json.dumps(fv.meta, sort_keys=True))}
    shipped = dict(model.c_files)
    headers = list(model.headers)
    for part_name in model.runtime_parts:
        part = RUNTIME_PARTS.get(part_name)
        if part is None:
            known = ", ".join(RUNTIME_PARTS)
            raise ModelError(f"model '{name}': runtime_parts names '{part_name}', not a part of roughgen ({known})")
        shipped.update({f: (paths.runtime_c_dir() / "shared" / f).read_text() for f in part.files})
        headers.append(part.header)
    tick = model.target_tick
    if tick is not None and tick.guards:
        fn = f"{name}_{tick.guards}"
        for kind in ("h", "c"):
            fname, template = f"{name}_tick.{kind}", f"tick.{kind}.jinja"
            shipped[fname] = render(template, **ctx, file=fname, template=template, fn=fn)
    for h in headers:
        source = "base/contract.py" if h in (p.header for p in RUNTIME_PARTS.values()) else f"model '{name}'"
        shipped[h.file] = render_header(h, source)
    for fname, text in shipped.items():
        if fname in files:
            raise ModelError(f"model '{name}': hand-written {fname} would overwrite a generated file")
        files[fname] = text
    manifest = {
        "model": name,
        "doc": model.doc,
        "source_hash": digest,
        "tools": tools(),
        "layout": "dense row-major",
        "functions": functions,
        "controllers": ctx["controller_meta"],
        "coordinates": model.coordinates,
        "contract": {
            "statuses": status_view(statuses(model)),
            "headers": {h.file: header_view(h) for h in headers},
            "runtime_parts": list(model.runtime_parts),
        },
        "files": {f: _sha(t) for f, t in sorted(files.items())},
    }
    return files, manifest


def _changes(old: dict | None, new: dict) -> list[tuple[str, str, int | None, int | None]]:
    before = (old or {}).get("functions", {})
    after = new["functions"]
    out: list[tuple[str, str, int | None, int | None]] = []
    for fn in sorted(set(before) | set(after)):
        b, a = before.get(fn), after.get(fn)
        if b is None:
            out.append((fn, "new", None, a["n_instructions"]))
        elif a is None:
            out.append((fn, "removed", b["n_instructions"], None))
        else:
            kind = "unchanged" if b.get("hash") == a["hash"] else "changed"
            out.append((fn, kind, b["n_instructions"], a["n_instructions"]))
    return out


def generate(
    names: list[str], *, check: bool = False, force: bool = False, progress: Progress = lambda s: None
) -> list[ModelReport]:
    """Bring ``generated/`` up to date for ``names`` (all-or-nothing across them).

    With ``check`` nothing is written: stale models are reported as "stale". A model whose sources
    changed is built in memory first, and is up to date if every file it would write is the one in its
    folder but the manifest (what the compiler sees did not change).
    Models whose source hash matches their manifest are not rebuilt.
    """
    reports: list[ModelReport] = []
    todo: list[str] = []
    for name in names:
        why = is_stale(name)
        if why is None and (check or not force):
            reports.append(ModelReport(name, "up to date"))
        elif check and why == SOURCES_CHANGED and _same_c(name, progress):
            reports.append(ModelReport(name, "up to date (its sources changed, its C did not)"))
        elif check:
            reports.append(ModelReport(name, f"stale ({why})"))
        else:
            todo.append(name)
    if not todo:
        return reports
    gen = paths.generated_dir()
    how = "the folder is regenerated from the model; put your change into the model instead"
    for name in todo:  # before any model is built: a refusal costs nothing
        check_replaceable(gen / name, marker=MANIFEST, force=force, how=how)
    with Swap() as swap:
        for name in todo:
            files, manifest = render_model(name, progress)
            folder = swap.stage(gen / name, marker=MANIFEST, force=force, how=how)
            _write(folder, {**files, MANIFEST: json.dumps(manifest, indent=2, sort_keys=True) + "\n"})
            other, edited = foreign_files(gen / name, MANIFEST) or ([], [])
            report = ModelReport(name, "generated", _changes(read_manifest(name), manifest), sorted(other + edited))
            reports.append(report)
        swap.commit()  # every model rendered and written: swap them all in, or none
    return reports


def _same_c(name: str, progress: Progress) -> bool:
    """Whether ``generated/<name>`` holds exactly the files the model renders now, its manifest aside."""
    files, _ = render_model(name, progress)
    folder = paths.generated_dir() / name
    on_disk = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()} - {MANIFEST}
    return on_disk == set(files) and all((folder / f).read_text() == text for f, text in files.items())


def _write(folder: Path, files: dict[str, str]) -> None:
    for fname, text in files.items():
        try:
            (folder / fname).write_text(text)
        except OSError as exc:
            raise OwnershipError(f"cannot write in {folder.parent}: {exc.strerror}") from None
