"""What every target provides, behind one small protocol: a library of a model's generated C, and
where the target has them, a deploy folder, a run against the host, and a sanitizer fuzz.

A target is a folder of ``codegen/targets/`` (its flags in ``__init__.py``, its templates and modules
beside them) whose ``target.py`` defines a :class:`Target`; :mod:`codegen.targets.registry` lists them.
Adding one (a Cortex-M7, say) is its folder and one line there.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from base.proc import BuildError
from codegen.build import Pending
from models.common.spec import ModelDef

Progress = Callable[[str], None]


class UnsupportedError(BuildError):
    """The target has no such step (the host has no deploy folder; the Cortex-M4 runs no sanitizers)."""


class Target:
    """A build target. ``library`` is required; the other steps say :class:`UnsupportedError` unless the
    target provides them."""

    #: The name users give (``--target NAME``).
    name = ""

    def library(self, model: str, precision: str) -> Pending:
        """The build of ``model``'s library in ``precision`` (compiled with the other pending ones)."""
        raise NotImplementedError

    def deploy(
        self,
        model: str,
        out: Path,
        *,
        precision: str,
        force: bool = False,
        n_vectors: int = 20,
        replay: list[dict[str, np.ndarray]] | None = None,
        mdef: ModelDef | None = None,
    ) -> Path:
        """A self-contained project folder at ``out`` that builds ``model`` for the target."""
        raise UnsupportedError(f"target '{self.name}' has no deploy folder (deploy to cortex-m4)")

    def run(
        self,
        model: str,
        *,
        vectors: int,
        progress: Progress,
        replay: list[dict[str, np.ndarray]] | None = None,
        function: str | None = None,
    ) -> dict:
        """``model``'s golden vectors (and ``replay``; or one generated ``function``'s) on the target against
        the host double build."""
        raise UnsupportedError(f"target '{self.name}' has no run against the host (run on cortex-m4)")

    def fuzz(self, model: str, out_dir: Path, *, iterations: int, seed: int, precision: str, mdef: ModelDef) -> Path:
        """A sanitizer fuzz harness of ``model`` in ``out_dir`` (the executable)."""
        raise UnsupportedError(f"target '{self.name}' runs no sanitizer fuzz (fuzz on the host)")
