"""The biped tick's ports are declared once (models/biped/tick.py): the generated C header and the
manifest (which the simulation's ctypes structs are built from) both come from that declaration, and
they agree field by field.

Layouts are compared against the host compiler itself: a small C program includes the header and
prints ``sizeof``/``offsetof`` of every field, in double and single precision.
"""

from __future__ import annotations

import ast
import ctypes
import dataclasses
import io
import json
import re
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

from base import paths
from base.contract import FIRST_OWN_STATUS, INT, REAL, Const, CStruct, DeclarationError, Field, Header
from codegen.build import run
from codegen.contract_c import render_header
from codegen.targets import STRICT, host
from models.biped import HERE, load_params, tick_ports
from models.biped.tick import FALLBACK, HEADER, TickPorts, check, declare
from models.biped.wbc import FEET, WBC
from models.common.urdf import parse
from runtime.cstruct import from_manifest, struct_type
from tests.conftest import ROOT

REALS = {"double": ctypes.c_double, "single": ctypes.c_float}
_MEMBER = re.compile(r"^\s*(?:biped_real|int)\s+(\w+)(?:\[\w+\])?;", re.M)


@pytest.fixture(scope="module")
def ports() -> TickPorts:
    return tick_ports()


@pytest.fixture(scope="module")
def generated_header(ports: TickPorts) -> Path:
    path = paths.generated_dir() / "biped" / HEADER
    assert path.is_file(), f"no {path}: run `roughgen generate biped`"
    return path


def header_members(text: str, struct: str) -> list[str]:
    """The member names of ``typedef struct {...} struct;`` in a header's text, in order."""
    for chunk in text.split("typedef struct {")[1:]:
        body, _, rest = chunk.partition("\n}")
        if rest.startswith(f" {struct};"):
            return _MEMBER.findall(body)
    raise AssertionError(f"no typedef of {struct}")


def c_layout(tmp: Path, include_dir: Path, header: str, structs: list[CStruct], precision: str) -> dict:
    """``{struct: {"size": n, "fields": {name: (offset, size)}}}`` as the host compiler lays them out."""
    lines = ["#include <stddef.h>", "#include <stdio.h>", f'#include "{header}"', "int main(void) {"]
    for s in structs:
        lines.append(f'  printf("{s.name} - %lu 0\\n", (unsigned long)sizeof({s.name}));')
        for f in s.fields:
            lines.append(
                f'  printf("{s.name} {f.name} %lu %lu\\n", (unsigned long)offsetof({s.name}, {f.name}), '
                f"(unsigned long)sizeof((({s.name} *)0)->{f.name}));"
            )
    lines += ["  return 0;", "}", ""]
    src, exe = tmp / f"layout_{precision}.c", tmp / f"layout_{precision}"
    src.write_text("\n".join(lines))
    single = ["-DROUGHGEN_SINGLE"] if precision == "single" else []
    run(
        [
            host.CC,
            *STRICT,
            *single,
            f"-I{include_dir}",
            f"-I{paths.generated_dir() / 'biped'}",
            str(src),
            "-o",
            str(exe),
        ]
    )
    out: dict = {}
    for row in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines():
        struct, field, a, b = row.split()
        entry = out.setdefault(struct, {"size": 0, "fields": {}})
        if field == "-":
            entry["size"] = int(a)
        else:
            entry["fields"][field] = (int(a), int(b))
    return out


def ctypes_layout(structs: list[CStruct], real: type) -> dict:
    out = {}
    for s in structs:
        t = struct_type(s, real)
        fields = {f[0]: (getattr(t, f[0]).offset, getattr(t, f[0]).size) for f in t._fields_}
        out[s.name] = {"size": ctypes.sizeof(t), "fields": fields}
    return out


def assert_same_layout(text: str, structs: list[CStruct], c: dict, real: type) -> None:
    py = ctypes_layout(structs, real)
    for s in structs:
        t = struct_type(s, real)
        names = [f[0] for f in t._fields_]
        assert header_members(text, s.name) == names, f"{s.name}: header members vs ctypes fields"
        assert list(c[s.name]["fields"]) == names, f"{s.name}: C fields vs ctypes fields"
        assert c[s.name] == py[s.name], f"{s.name}: C layout {c[s.name]} != ctypes {py[s.name]}"


def test_sizes_come_from_the_model(ports):
    nj = len(parse(HERE / "model.urdf").moving)
    assert ports.nj == nj
    assert ports.nx == 6 + nj + 6 * len(FEET)  # dv and the soles' wrenches, as models/biped/wbc.py defines x
    faces = sum(len(f) for f in WBC(parse(HERE / "model.urdf"), load_params()).faces)
    assert ports.nm == 6 + nj + faces + 6 * len(FEET)
    assert ports.nq == 7 + nj and ports.nv == 6 + nj
    assert ports.const("FALLBACK") == FALLBACK == FIRST_OWN_STATUS


def test_generated_header_is_the_declaration(ports, generated_header):
    text = render_header(ports.header(), "model 'biped'")
    assert generated_header.read_text() == text, "stale biped_wbc_ports.h: run `roughgen generate biped`"
    hand = (paths.generated_dir() / "biped" / "biped_wbc.h").read_text()
    assert f'#include "{HEADER}"' in hand
    assert "typedef struct" not in hand and "#define BIPED_WBC_N" not in hand, "biped_wbc.h declares ports again"


@pytest.mark.parametrize("precision", ["double", "single"])
def test_header_and_ctypes_agree_field_by_field(tmp_path, ports, generated_header, precision):
    structs = [ports.wbc_out, ports.ik_out]
    text = generated_header.read_text()
    c = c_layout(tmp_path, generated_header.parent, HEADER, structs, precision)
    assert_same_layout(text, structs, c, REALS[precision])
    manifest = json.loads((generated_header.parent / "manifest.json").read_text())
    declared = manifest["contract"]["headers"][HEADER]["structs"]
    viewed = [from_manifest(s.name, declared[s.name]) for s in structs]
    assert ctypes_layout(viewed, REALS[precision]) == ctypes_layout(structs, REALS[precision])


@pytest.mark.parametrize("precision", ["double", "single"])
def test_a_changed_declaration_changes_both_sides(tmp_path, ports, precision):
    """Two joints more and a new int between two real arrays (padding in double): the header and the
    ctypes type follow the declaration with no other edit."""
    grown = declare(ports.nq + 2, ports.nv + 2, ports.nj + 2, ports.nx + 2, ports.nm + 4)
    tau, rest = grown.wbc_out.fields[0], grown.wbc_out.fields[1:]
    wbc_out = dataclasses.replace(grown.wbc_out, fields=(tau, Field("mode", INT, None, "a new port"), *rest))
    structs = [wbc_out, grown.ik_out]
    header = Header(
        "changed_ports.h",
        "a changed declaration",
        prefix="biped",
        literal="BIPED_LIT",
        includes=("biped_real.h",),
        consts=grown.consts,
        structs=tuple(structs),
    )
    text = render_header(header, "a test")
    (tmp_path / "changed_ports.h").write_text(text)
    real = REALS[precision]
    c = c_layout(tmp_path, tmp_path, "changed_ports.h", structs, precision)
    assert_same_layout(text, structs, c, real)
    width = ctypes.sizeof(real)
    assert c["biped_wbc_out"]["fields"]["tau"][1] == (ports.nj + 2) * width
    assert "mode" in c["biped_wbc_out"]["fields"] and "mode" in dict(struct_type(wbc_out, real)._fields_)
    before = ctypes_layout([ports.wbc_out], real)["biped_wbc_out"]
    assert c["biped_wbc_out"]["size"] > before["size"]


def test_control_declares_no_layout_of_its_own():
    src = (ROOT / "sim" / "biped" / "control.py").read_text()
    numbers = [t.string for t in tokenize.generate_tokens(io.StringIO(src).readline) if t.type == tokenize.NUMBER]
    assert not {"50", "12"} & set(numbers), f"size literals in sim/biped/control.py: {numbers}"
    assert "_fields_" not in src, "sim/biped/control.py writes a ctypes field list by hand"
    for folder in ("sim", "bench", "tests"):
        for py in sorted(set((ROOT / folder).rglob("*.py")) - {Path(__file__).resolve()}):
            assert not re.search(r"\bqp_it\b", py.read_text()), f"{py}: qp_it (the C field is qp_iterations)"


def test_the_check_refuses_a_library_of_another_model(ports):
    manifest = json.loads((paths.generated_dir() / "biped" / "manifest.json").read_text())
    check(manifest)
    for p in manifest["functions"]["wbc_qp"]["inputs"]:
        if p["name"] == "tau_prev":
            p["shape"] = [ports.nj - 1, 1]
    with pytest.raises(ValueError, match=rf"NJ {ports.nj - 1} \(the tick declares {ports.nj}\)"):
        check(manifest)


def test_declarations_refuse_what_c_would():
    with pytest.raises(DeclarationError, match="not a C identifier"):
        Field("2x", REAL, 3)
    with pytest.raises(DeclarationError, match="kind"):
        Field("x", "float", 3)
    with pytest.raises(DeclarationError, match="used twice"):
        CStruct("s", (Field("a", INT), Field("a", REAL)))
    n = Const("S_N", 4)
    with pytest.raises(DeclarationError, match="S_N"):
        Header("s.h", "s", prefix="s", structs=(CStruct("s", (Field("a", REAL, n),)),))


def test_the_declarations_need_no_casadi():
    tree = ast.parse((ROOT / "base" / "contract.py").read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert imported <= set(sys.stdlib_module_names) | {"__future__", "base"}, imported
    code = "import sys, runtime.cstruct; assert not {'casadi', 'models'} & set(sys.modules), sorted(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
