"""``whole_body_terms`` (M, b, J, Jdot_v, com in one function) against the separate functions it
replaces: in CasADi and in the generated C, at the biped's sampled states."""

from __future__ import annotations

import numpy as np

from base import paths
from codegen.registry import load_model
from codegen.targets.host.build import build_host
from models.common.urdf_model import WHOLE_BODY_TERMS
from runtime.loader import Library


def test_equals_the_separate_functions_in_casadi_and_in_c():
    mdef = load_model("biped")
    by_name = {f.name(): f for f in mdef.functions}
    lib = Library(build_host("biped"), paths.generated_dir() / "biped" / "manifest.json")
    rng = np.random.default_rng(39)
    sample = mdef.samplers["whole_body_terms"]
    for _ in range(8):
        x = sample(rng)
        fused = by_name["whole_body_terms"].call({"q": x["q"], "v": x["v"]})
        fused_c = lib.functions["whole_body_terms"](q=x["q"], v=x["v"])
        for fn, out in WHOLE_BODY_TERMS.items():
            f = by_name[fn]
            args = {name: x[name] for name in f.name_in()}
            alone = np.array(f.call(args)[f.name_out()[0]])
            scale = max(1.0, float(np.max(np.abs(alone))))
            np.testing.assert_allclose(np.array(fused[out]), alone, rtol=0, atol=1e-12 * scale, err_msg=fn)
            alone_c = lib.functions[fn](**args)[f.name_out()[0]]
            np.testing.assert_allclose(fused_c[out], alone_c, rtol=0, atol=1e-12 * scale, err_msg=fn)
