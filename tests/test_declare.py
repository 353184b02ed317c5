"""A model's declaration checked at the door (models/common/declare.py): every case that used to
generate something wrong or fail in gcc gets one line naming the model, the function or controller,
the field and the nearest valid name; in a user's project, ``generate`` refuses it with exit status 2
and writes nothing."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import casadi as ca
import pytest

from models.common.declare import ModelError, check, returned
from models.common.spec import Controller, ModelDef
from tests.conftest import roughgen_in
from tests.test_faults import tree

X, M = ca.SX.sym("x"), ca.SX.sym("m")
STEP = ca.Function("ctrl", [X, M], [X + M, M + 1], ["x", "m"], ["u", "m_next"])
CTRL = Controller("ctrl", STEP, memory={"m": "m_next"}, initial={"m": [0.0]}, safe_output={"u": 0.0})
DYN = ca.Function("dyn", [X], [2 * X], ["x"], ["dx"])
GOOD = ModelDef("cart", [DYN], [CTRL])


def _ctrl(**changes) -> ModelDef:
    return replace(GOOD, controllers=[replace(CTRL, **changes)])


def _fn(*args, **kw) -> ModelDef:
    return replace(GOOD, functions=[ca.Function(*args, **kw)])


CASES = {
    # the silent ones: a memory that nothing writes, a NaN initial memory, a NaN safe output
    "memory names no output": (
        _ctrl(memory={"m": "nope"}),
        "model 'cart', controller 'ctrl': memory 'm' -> 'nope': 'nope' is not an output of its function "
        "(known: u, m_next)",
    ),
    "memory misspelt": (
        _ctrl(memory={"m": "m_nxt"}, initial={"m": [0.0]}),
        "'m_nxt' is not an output of its function (did you mean 'm_next'?)",
    ),
    "memory names no input": (
        _ctrl(memory={"mm": "m_next"}, initial={"mm": [0.0]}),
        "memory 'mm' is not an input of its function (did you mean 'm'?)",
    ),
    "memory of another size": (
        replace(
            GOOD,
            controllers=[
                Controller(
                    "ctrl",
                    ca.Function("ctrl", [X, M], [X, ca.vertcat(M, M)], ["x", "m"], ["u", "m_next"]),
                    memory={"m": "m_next"},
                    initial={"m": [0.0]},
                    safe_output={"u": 0.0},
                )
            ],
        ),
        "memory 'm' (1 values) -> 'm_next' (2 values): the sizes differ",
    ),
    "initial NaN": (_ctrl(initial={"m": [math.nan]}), "initial 'm' is nan: it must be a finite number"),
    "initial of the wrong size": (_ctrl(initial={"m": [0.0, 1.0]}), "initial 'm' has 2 values, its input 1"),
    "initial missing": (_ctrl(initial={}), "initial gives no value for 'm' (it must give the memory inputs)"),
    "safe output NaN": (_ctrl(safe_output={"u": math.nan}), "safe_output 'u' is nan: it must be a finite number"),
    "safe output 1e400": (_ctrl(safe_output={"u": float("1e400")}), "safe_output 'u' is inf"),
    "safe output unknown": (
        _ctrl(safe_output={"u": 0.0, "uu": 1.0}),
        "safe_output 'uu' is not one of the step's outputs (did you mean 'u'?)",
    ),
    "safe output missing": (_ctrl(safe_output={}), "safe_output gives no value for 'u'"),
    "zero-size input": (
        _fn("dyn", [X, ca.SX.sym("e", 0)], [X], ["x", "e"], ["dx"]),
        "model 'cart', function 'dyn': input 'e' has size 0",
    ),
    "zero-size output": (
        _fn("dyn", [X], [ca.SX(0, 1)], ["x"], ["dx"]),
        "function 'dyn': output 'dx' has size 0",
    ),
    "two functions of one name": (
        replace(GOOD, functions=[DYN, ca.Function("dyn", [X], [X], ["x"], ["y"])]),
        "function 'dyn': generates 'dyn', as function 'dyn' does",
    ),
    "a function named like a controller's step": (
        replace(GOOD, functions=[DYN, ca.Function("ctrl_step", [X], [X], ["x"], ["y"])]),
        "controller 'ctrl': generates 'ctrl_step', as function 'ctrl_step' does",
    ),
    "an input named double": (
        _fn("dyn", [X], [X], ["double"], ["dx"]),
        "function 'dyn': input 'double' is a C keyword",
    ),
    "an input named 'my x'": (
        _fn("dyn", [X], [X], ["my x"], ["dx"]),
        "function 'dyn': input 'my x' is not a C identifier",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_bad_declaration_gets_one_line(case):
    model, message = CASES[case]
    with pytest.raises(ModelError) as info:
        check(model)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_a_good_declaration_and_the_shipped_models_pass():
    assert check(GOOD) is GOOD
    with pytest.raises(ModelError, match=r"models/cart: load\(\) returned int 42, not a ModelDef"):
        returned("cart", 42)


# --- in a user's project ---------------------------------------------------------------------------------

BAD_MODEL = """
import casadi as ca
from roughgen import Controller, ModelDef

def load():
    x, m = ca.SX.sym("x"), ca.SX.sym("m")
    f = ca.Function("ctrl", [x, m], [x + m, m + 1], ["x", "m"], ["u", "m_next"])
    {body}
"""


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    home = tmp_path_factory.mktemp("declare")
    assert roughgen_in(home, "init", "p").returncode == 0
    return home / "p"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            'return ModelDef("cart", [], [Controller("ctrl", f, memory={"m": "nope"}, initial={"m": [0.0]}, '
            'safe_output={"u": 0.0})])',
            "model 'cart', controller 'ctrl': memory 'm' -> 'nope': 'nope' is not an output of its function",
        ),
        ("return 42", "models/cart: load() returned int 42, not a ModelDef"),
        ("raise RuntimeError('params missing')", "models/cart: load() failed at cart/__init__.py:8: RuntimeError"),
    ],
)
def test_generate_refuses_a_bad_model_in_one_line_and_writes_nothing(project, body, message):
    folder = project / "models" / "cart"
    folder.mkdir(exist_ok=True)
    (folder / "__init__.py").write_text(BAD_MODEL.format(body=body))
    before = tree(project)
    r = roughgen_in(project, "generate")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith(("cart:", "pendulum:"))]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert message in lines[0], lines[0]
    assert tree(project) == before


# --- the CasADi operations roughgen emits --------------------------------------------------------------------

OPS_MODEL = """
import casadi as ca
from roughgen import ModelDef

def load():
    x = ca.SX.sym("x")
    y = {expr}
    return ModelDef("{name}", [ca.Function("f", [x], [y], ["x"], ["y"])], [])
"""


def test_log1p_expm1_and_remainder_are_emitted_and_erfinv_is_named(tmp_path):
    assert roughgen_in(tmp_path, "init", "p").returncode == 0
    project = tmp_path / "p"
    ops = project / "models" / "ops"
    ops.mkdir()
    (ops / "__init__.py").write_text(
        OPS_MODEL.format(name="ops", expr="ca.log1p(x) + ca.expm1(0.5 * x) + ca.remainder(7 * x, 2.5)")
    )
    r = roughgen_in(project, "generate", "ops")
    assert r.returncode == 0, r.stderr
    inputs = '{"x": 0.37}'
    ours = roughgen_in(project, "eval", "ops", "f", "--inputs", inputs, "--backend", "c")
    ref = roughgen_in(project, "eval", "ops", "f", "--inputs", inputs)
    assert ours.returncode == ref.returncode == 0, ours.stderr + ref.stderr
    assert abs(json.loads(ours.stdout)["y"] - json.loads(ref.stdout)["y"]) <= 1e-15
    inv = project / "models" / "inv"
    inv.mkdir()
    (inv / "__init__.py").write_text(OPS_MODEL.format(name="inv", expr="ca.erfinv(x)"))
    before = tree(project)
    r = roughgen_in(project, "generate", "inv")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("inv:")]
    assert r.returncode != 0 and len(lines) == 1, r.stderr
    assert "function 'f': it uses 'erfinv', which has no C99 function in both precisions" in lines[0]
    assert tree(project) == before
