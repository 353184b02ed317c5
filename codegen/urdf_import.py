"""``roughgen generate --urdf PATH --name NAME``: a URDF robot as ``models/NAME/``, staged and swapped in.

The folder holds the URDF, ``frames.toml`` (the frames, the base chosen, and the ``--mend-inertia`` and
``--allow-massless`` flags given, so that every regeneration reads the URDF the same way) and roughgen's
marker (:mod:`base.owned`). What the import decided is said: the base and why, each note on the file,
each inertia mended. A name is a C
prefix and a folder name: lowercase letters, digits and ``_``, not a Python keyword, not a folder
``models/`` already holds for something else, not the runtime's ``rg`` prefix. An existing URDF model
of that name is replaced only with ``force``, and only if roughgen wrote it.
"""

from __future__ import annotations

import keyword
import re
from collections.abc import Callable
from pathlib import Path

from base.errors import RoughgenError
from base.owned import MARKER, OwnershipError, Swap, write_marker
from models.common.urdf import URDFError, parse
from models.common.urdf_model import FRAMES_FILE, URDF_FILE, leaf_links

NAME = re.compile(r"[a-z][a-z0-9_]{0,31}")
#: Prefixes the runtime and the shared C already use.
RESERVED = ("rg", "common")


class URDFImportError(RoughgenError, ValueError):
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


def frames_toml(frames: list[str], base: str, *, mend_inertia: bool = False, allow_massless: bool = False) -> str:
    text = "frames = [" + ", ".join(toml_string(f) for f in frames) + "]\n"
    text += f"base = {toml_string(base)}\n"
    if mend_inertia:
        text += "mend_inertia = true  # unphysical bodies moved to the nearest physical inertia (generate lists them)\n"
    if allow_massless:
        text += "allow_massless = true  # bodies without mass accepted: the mass matrix may be singular\n"
    return text


def stage_model(
    swap: Swap,
    models_dir: Path,
    name: str,
    urdf: Path,
    frames: list[str] | None,
    *,
    force: bool = False,
    base: str | None = None,
    mend_inertia: bool = False,
    allow_massless: bool = False,
    say: Callable[[str], None] = print,
) -> Path:
    """Check the name and the URDF, then stage ``models_dir/name/`` in ``swap`` (not yet swapped in);
    ``say`` hears the base chosen, the notes and the mends."""
    check_name(models_dir, name, force)
    try:
        text = urdf.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFImportError(f"cannot read {urdf}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        tree = parse(text, allow_massless=allow_massless, base=base, mend_inertia=mend_inertia)
    except URDFError as exc:
        raise URDFImportError(f"{urdf}: {exc}") from None
    say(f"{name}: {tree.base} base ({tree.base_why}){'' if base else '; --base fixed|floating chooses'}")
    for note in tree.notes:
        say(f"{name}: note: {note}")
    for mend in tree.mends:
        say(f"{name}: mended: {mend.line()}")
    unknown = [f for f in frames or [] if f not in tree.inertials]
    if unknown:
        raise URDFImportError(f"--frames: no link named {', '.join(map(repr, unknown))} in {urdf.name}")
    try:
        folder = swap.stage(models_dir / name, force=force, how="choose another --name")
    except OwnershipError as exc:
        raise URDFImportError(str(exc)) from None
    (folder / URDF_FILE).write_text(text)
    settings = frames_toml(
        frames or leaf_links(tree), tree.base, mend_inertia=mend_inertia, allow_massless=allow_massless
    )
    (folder / FRAMES_FILE).write_text(settings)
    write_marker(folder, "generate --urdf")
    return folder
