"""The pinned tool versions every generated file names (and every model's source hash covers)."""

from __future__ import annotations

from importlib import metadata

from codegen import __version__


def tools() -> dict[str, str]:
    """roughgen's, CasADi's and jinja2's versions."""
    return {"roughgen": __version__, "casadi": metadata.version("casadi"), "jinja2": metadata.version("jinja2")}
