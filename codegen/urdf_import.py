"""``roughgen generate --urdf PATH --name NAME``: a URDF robot as ``models/NAME/``, staged and swapped in.

The folder holds the URDF, ``frames.toml`` and roughgen's marker (:mod:`codegen.owned`). A name is a C
prefix and a folder name: lowercase letters, digits and ``_``, not a Python keyword, not a folder
``models/`` already holds for something else, not the runtime's ``rg`` prefix. An existing URDF model
of that name is replaced only with ``force``, and only if roughgen wrote it.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path

from codegen.owned import MARKER, OwnershipError, Swap, write_marker
from models.common.urdf import URDFError, parse
from models.common.urdf_model import FRAMES_FILE, URDF_FILE, leaf_links

NAME = re.compile(r"[a-z][a-z0-9_]{0,31}")
#: Prefixes the runtime and the shared C already use.
RESERVED = ("rg", "common")


class URDFImportError(ValueError):
    """A name or a URDF that cannot become a model; one line."""


def check_name(models_dir: Path, name: str, force: bool) -> None:
    """Raise :class:`URDFImportError` unless ``name`` can be a new (or, with ``force``, a replaced) URDF model."""
    if not NAME.fullmatch(name):
        raise URDFImportError(f"--name '{name}': lowercase letters, digits and '_', starting with a letter, 32 at most")
    if keyword.iskeyword(name) or keyword.issoftkeyword(name) or name in RESERVED:
        raise URDFImportError(f"--name '{name}' is reserved (a Python keyword or a prefix roughgen uses)")
    folder = models_dir / name
    if not folder.exists():
        return
    if not (folder / MARKER).is_file() or (folder / "__init__.py").exists():
        raise URDFImportError(f"--name '{name}': models/{name} is a model roughgen did not write; choose another name")
    if not force:
        raise URDFImportError(f"--name '{name}': models/{name} exists; give --force to replace it, or choose another")


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def frames_toml(frames: list[str], allow_massless: bool = False) -> str:
    text = "frames = [" + ", ".join(toml_string(f) for f in frames) + "]\n"
    return text + (
        "allow_massless = true  # bodies without mass accepted: the mass matrix may be singular\n"
        if allow_massless
        else ""
    )


def stage_model(
    swap: Swap,
    models_dir: Path,
    name: str,
    urdf: Path,
    frames: list[str] | None,
    *,
    force: bool = False,
    allow_massless: bool = False,
) -> Path:
    """Check the name and the URDF, then stage ``models_dir/name/`` in ``swap`` (not yet swapped in)."""
    check_name(models_dir, name, force)
    try:
        text = urdf.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFImportError(f"cannot read {urdf}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        tree = parse(text, allow_massless=allow_massless)
    except URDFError as exc:
        raise URDFImportError(f"{urdf}: {exc}") from None
    unknown = [f for f in frames or [] if f not in tree.inertials]
    if unknown:
        raise URDFImportError(f"--frames: no link named {', '.join(map(repr, unknown))} in {urdf.name}")
    try:
        folder = swap.stage(models_dir / name, force=force, how="choose another --name")
    except OwnershipError as exc:
        raise URDFImportError(str(exc)) from None
    (folder / URDF_FILE).write_text(text)
    (folder / FRAMES_FILE).write_text(frames_toml(frames or leaf_links(tree), allow_massless))
    write_marker(folder, "generate --urdf")
    return folder
