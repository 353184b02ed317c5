"""The host as a target: shared libraries for the loader, and the sanitizer fuzz."""

from __future__ import annotations

from pathlib import Path

from codegen.build import Pending
from codegen.targets.host.build import host_library
from codegen.targets.host.fuzz import build_fuzzer
from codegen.targets.target import Target
from models.common.spec import ModelDef


class Host(Target):
    name = "host"

    def library(self, model: str, precision: str) -> Pending:
        return host_library(model, precision)

    def fuzz(self, model: str, out_dir: Path, *, iterations: int, seed: int, precision: str, mdef: ModelDef) -> Path:
        return build_fuzzer(model, out_dir, iterations, seed=seed, precision=precision, mdef=mdef)


TARGET = Host()
