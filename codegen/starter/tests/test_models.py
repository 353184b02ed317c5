"""Every model of this project: the generated C equals CasADi, survives the sanitizer fuzz, and
builds for the Cortex-M4. Run `roughgen generate` first; then `pytest`."""

from __future__ import annotations

import pytest

from roughgen.checks import TOLERANCE, c_vs_casadi, cortex_m4_build, cross_compiler, model_names, sanitizer_fuzz

MODELS = model_names()


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", MODELS)
def test_c_equals_casadi(name, precision):
    errors = c_vs_casadi(name, precision, n=200)
    assert max(errors.values()) <= TOLERANCE[precision]


@pytest.mark.parametrize("name", MODELS)
def test_sanitizer_fuzz(name, tmp_path):
    assert sanitizer_fuzz(name, tmp_path, iterations=500) > 0


@pytest.mark.skipif(cross_compiler() is None, reason="arm-none-eabi-gcc not installed")
@pytest.mark.parametrize("name", MODELS)
def test_cortex_m4_build(name):
    assert cortex_m4_build(name, "single").is_file()
