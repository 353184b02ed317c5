"""Generation: models -> ``generated/<model>/``, deterministic, atomic and incremental."""

from __future__ import annotations

import ast
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from base import paths
from base.owned import OwnershipError, Swap, check_replaceable, foreign_files
from codegen import __version__
from codegen.registry import load_model
from codegen.render import render, template_files
from codegen.views import model_views
from models.common.declare import ModelError
from models.common.spec import ModelDef

#: The generator's entry module: it and every ``codegen`` module it imports, however deeply, are what
#: the generator is (:func:`generator_files`).
GENERATOR_ENTRY = "generate.py"
MANIFEST = "manifest.json"

Progress = Callable[[str], None]


def tools() -> dict[str, str]:
    """Pinned tool versions written into every generated file."""
    return {"roughgen": __version__, "casadi": metadata.version("casadi"), "jinja2": metadata.version("jinja2")}


def generator_files() -> list[Path]:
    """``codegen/generate.py`` and every module of ``codegen`` it imports, transitively (read from their
    import statements, so a new module the generator uses is part of the hash without a list to keep)."""
    folder = paths.install_root() / "codegen"
    seen: set[Path] = set()
    todo = [folder / GENERATOR_ENTRY]
    while todo:
        path = todo.pop()
        if path in seen or not path.is_file():
            continue
        seen.add(path)
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names: list[str] = []
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] != "codegen":
                    continue
                rel = Path(*parts[1:])
                todo += [folder / rel.with_suffix(".py"), folder / rel / "__init__.py"] if parts[1:] else []
        if path.name != "__init__.py":
            todo.append(path.parent / "__init__.py")
    return sorted(seen)


def model_sources(name: str) -> list[Path]:
    """Files a model is built from: its folder in the project, the shared ``models/common`` and C."""
    own = paths.project().models / name
    files: list[Path] = []
    for folder in (own, paths.install_root() / "models" / "common", paths.runtime_c_dir() / "shared"):
        files += [p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    return sorted(files)


def _label(p: Path) -> str:
    """A source's name in the hash: relative to the project, else to the installation (never absolute)."""
    for base in (paths.root(), paths.install_root()):
        if p.is_relative_to(base):
            return str(p.relative_to(base))
    raise ValueError(f"{p} is neither in the project nor in roughgen")


def source_hash(name: str) -> str:
    """SHA-256 over the model's sources, the generator and its templates, and tool versions."""
    h = hashlib.sha256()
    h.update(json.dumps(tools(), sort_keys=True).encode())
    gen = generator_files()
    # in the order of the labels, so that where the project and roughgen sit changes nothing
    ordered = sorted(model_sources(name), key=lambda p: Path(_label(p)).parts)
    for p in [*ordered, *gen, *template_files()]:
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
        return "model sources, generator or tool versions changed"
    folder = paths.generated_dir() / name
    other, edited = foreign_files(folder, MANIFEST) or ([], [])  # the manifest is the folder's marker
    missing = [f for f in manifest.get("files", {}) if not (folder / f).is_file()]
    if missing or edited:
        return f"{sorted(missing + edited)[0]} is missing or was edited"
    if other:
        return f"unexpected files: {', '.join(other)}"
    return None


def render_model(name: str, digest: str, progress: Progress) -> tuple[dict[str, str], dict]:
    """Build the model and render all its files (in memory); returns files and manifest."""

    progress(f"{name}: building the symbolic model")
    return render_def(load_model(name), digest, progress)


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
    for fname, text in model.c_files.items():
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

    With ``check`` nothing is written: stale models are reported as "stale".
    Models whose source hash matches their manifest are not rebuilt.
    """
    reports: list[ModelReport] = []
    todo: list[str] = []
    for name in names:
        why = is_stale(name)
        if why is None and (check or not force):
            reports.append(ModelReport(name, "up to date"))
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
            digest = source_hash(name)
            files, manifest = render_model(name, digest, progress)
            folder = swap.stage(gen / name, marker=MANIFEST, force=force, how=how)
            _write(folder, {**files, MANIFEST: json.dumps(manifest, indent=2, sort_keys=True) + "\n"})
            other, edited = foreign_files(gen / name, MANIFEST) or ([], [])
            report = ModelReport(name, "generated", _changes(read_manifest(name), manifest), sorted(other + edited))
            reports.append(report)
        swap.commit()  # every model rendered and written: swap them all in, or none
    return reports


def _write(folder: Path, files: dict[str, str]) -> None:
    for fname, text in files.items():
        try:
            (folder / fname).write_text(text)
        except OSError as exc:
            raise OwnershipError(f"cannot write in {folder.parent}: {exc.strerror}") from None
