"""Regression golden: the generated controller's outputs on seeded inputs, kept as text.

A model edit that changes the controller's numbers shows up here as a reviewable
diff of ``tests/golden/sixtrack_ctrl.json``; accept it with ``make test-update``.
"""

from __future__ import annotations

import json
import os

import numpy as np

from tests.conftest import ROOT

GOLDEN = ROOT / "tests" / "golden" / "sixtrack_ctrl.json"


def compute(sixtrack, lib_double) -> list[dict]:
    ctrl = lib_double.controllers["ctrl"]
    ctrl.reset()
    rng = np.random.default_rng(99)
    rows = []
    for _ in range(5):
        x = sixtrack.controllers[0].sample(rng)
        status, out = ctrl.step(**x)
        rows.append({"status": status, "u": [float(f"{v:.12g}") for v in out["u"]]})
    return rows


def test_controller_golden(sixtrack, lib_double):
    rows = compute(sixtrack, lib_double)
    if os.environ.get("ROUGHGEN_UPDATE_GOLDEN") == "1":
        GOLDEN.write_text(json.dumps(rows, indent=1) + "\n")
    expected = json.loads(GOLDEN.read_text())
    for got, want in zip(rows, expected, strict=True):
        assert got["status"] == want["status"]
        np.testing.assert_allclose(got["u"], want["u"], rtol=1e-9, atol=1e-12)
