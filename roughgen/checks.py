"""The checks for a project's tests: C vs CasADi on the model's samplers, the sanitizer fuzz, the
Cortex-M4 build (see :mod:`codegen.checks`)."""

from codegen.checks import TOLERANCE, CheckError, c_vs_casadi, cortex_m4_build, cross_compiler, sanitizer_fuzz
from models.registry import model_names

__all__ = [
    "TOLERANCE",
    "CheckError",
    "c_vs_casadi",
    "cortex_m4_build",
    "cross_compiler",
    "model_names",
    "sanitizer_fuzz",
]
