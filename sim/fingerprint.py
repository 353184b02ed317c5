"""Fingerprints of what a run depends on, found from what it imports rather than listed by hand.

:func:`imported_modules` follows the ``import`` statements of roughgen's own packages from a module,
statically (every import in the file, at any depth), to every module of ours it can reach.
:func:`run_sources` adds the data files beside those modules (parameters, templates, kept tunes,
C kernels). The target configuration (compiler and flags) and the generated C are hashed by the
caller, as data; :func:`run_fingerprint` puts it all together for a run of one model.
"""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

from base.project import INSTALL
from codegen.objcache import compiler_id
from codegen.targets import host

#: roughgen's own packages: imports of anything else (numpy, pybullet) are pinned in pyproject.toml.
OURS = ("models", "codegen", "runtime", "sim", "bench", "roughgen")
#: Files beside a module that a run may read.
DATA = (".toml", ".json", ".jinja", ".c", ".h", ".urdf")


def _file(module: str, base: Path) -> Path | None:
    """The source of one of our modules under ``base`` (found without importing it)."""
    stem = base.joinpath(*module.split("."))
    for path in (stem.with_suffix(".py"), stem / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path: Path, module: str) -> set[str]:
    """The modules of ours that ``path`` (the module ``module``) names in its import statements."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}  # ``from pkg import module``
    return {m for m in found if m.split(".")[0] in OURS}


def imported_modules(*roots: str, base: Path = INSTALL) -> dict[str, Path]:
    """Every module of ours (under ``base``) reachable through imports from ``roots``, with the packages
    holding them."""
    seen: dict[str, Path] = {}
    todo = list(roots)
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        path = _file(module, base)
        if path is None:  # a name imported from a module, not a module
            continue
        seen[module] = path
        parents = [module.rsplit(".", k)[0] for k in range(1, module.count(".") + 1)]
        todo += [*_imports(path, module), *parents]
    return seen


def run_sources(*roots: str, base: Path = INSTALL) -> list[Path]:
    """The Python files the runs import and the data files beside them, sorted."""
    files = set(imported_modules(*roots, base=base).values())
    for folder in {p.parent for p in files}:
        files |= {f for f in folder.iterdir() if f.is_file() and f.suffix in DATA}
    return sorted(files)


def digest(files: list[Path], base: Path, *data: object) -> str:
    """SHA-256 over ``files`` (named relative to ``base``, else by name) and the ``data`` objects' reprs."""
    h = hashlib.sha256()
    for f in files:
        name = f.relative_to(base).as_posix() if f.is_relative_to(base) else f.name
        h.update(name.encode() + b"\0" + hashlib.sha256(f.read_bytes()).digest())
    for d in data:
        h.update(repr(d).encode() + b"\0")
    return h.hexdigest()


def run_fingerprint(module: str, model: str, base: Path = INSTALL) -> str:
    """What a run of ``model`` started from ``module`` depends on: the modules it imports and the data
    beside them, ``generated/<model>``, the host target's compiler identity and flags (its library is
    built with them), and the pins in ``pyproject.toml``. ``base``: the installation (a test's copy)."""
    files = run_sources(module, base=base)
    files += sorted(p for p in (base / "generated" / model).glob("*") if p.is_file())
    files.append(base / "pyproject.toml")
    target = {"cc": host.CC, "cflags": host.CFLAGS, "ldflags": host.LDFLAGS}
    return digest([f for f in files if f.is_file()], base, target, compiler_id(host.CC))
