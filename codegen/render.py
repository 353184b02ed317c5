"""The one strict jinja2 environment and its render entry point."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import jinja2

CODEGEN_DIR = Path(__file__).parent
#: Searched in order: generator templates, then target templates. A layer above keeps its own
#: templates beside its code and renders them with :func:`render_from`.
TEMPLATE_DIRS = (CODEGEN_DIR / "templates", CODEGEN_DIR / "targets")


def aligned(rows: list[tuple[str, str]], indent: str = "") -> str:
    """C lines ``code /* comment */``, one per row, the comments starting in one column (a row without a
    comment is the code alone)."""
    width = max((len(code) for code, comment in rows if comment), default=0)
    lines = [f"{indent}{code:<{width}} /* {comment} */" if comment else f"{indent}{code}" for code, comment in rows]
    return "".join(line + "\n" for line in lines)


@cache
def _env(dirs: tuple[Path, ...] = TEMPLATE_DIRS) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader([str(d) for d in dirs]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["aligned"] = aligned
    return env


def environment() -> jinja2.Environment:
    """The generator's environment (its templates, strict undefined names)."""
    return _env()


def render(template_name: str, **context: object) -> str:
    """Render ``template_name`` (a path under ``codegen/templates`` or ``codegen/targets``)."""
    return _env().get_template(template_name).render(**context)


def render_from(folder: Path, template_name: str, **context: object) -> str:
    """Render ``folder/template_name`` in the same strict environment (a simulator's URDF, a harness)."""
    return _env((folder,)).get_template(template_name).render(**context)


def template_files() -> list[Path]:
    """The generator's templates, sorted: their content is part of each model's source hash.

    Target templates (``codegen/targets``) shape deploy folders, not ``generated/``."""
    return sorted((CODEGEN_DIR / "templates").rglob("*.jinja"))
