"""The Cortex-M4F as a target: static libraries, deploy folders, and runs under QEMU."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from codegen.build import Pending
from codegen.targets.cortex_m4.build import m4_library
from codegen.targets.cortex_m4.deploy import deploy
from codegen.targets.cortex_m4.run import run_target
from codegen.targets.target import Progress, Target
from models.common.spec import ModelDef


class CortexM4(Target):
    name = "cortex-m4"

    def library(self, model: str, precision: str) -> Pending:
        return m4_library(model, precision)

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
        return deploy(model, out, precision=precision, n_vectors=n_vectors, force=force, replay=replay, mdef=mdef)

    def run(
        self,
        model: str,
        *,
        vectors: int,
        progress: Progress,
        replay: list[dict[str, np.ndarray]] | None = None,
        function: str | None = None,
    ) -> dict:
        return run_target(model, vectors=vectors, progress=progress, replay=replay, function=function)


TARGET = CortexM4()
