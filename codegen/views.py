"""Plain data the templates render: names, declarations, pointers, sizes."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import casadi as ca

from base.contract import MODEL_STATUSES, Status
from codegen.emit import MATH_FUNCS, make_kernel
from codegen.layout import Port, ports, row_major, split_step
from models.common.spec import Controller, ModelDef


@dataclass(frozen=True)
class PortRef:
    """A port handed to a template: its name, size and pointer expression, from the port itself."""

    port: Port

    @property
    def name(self) -> str:
        return self.port.name

    @property
    def size(self) -> int:
        return self.port.size

    def ptr(self, struct: str) -> str:
        return self.port.ptr(struct)


@dataclass(frozen=True)
class PortView(PortRef):
    """A port as the generator's templates see it: declaration, pointer, the controller's values."""

    decl: str = ""
    safe: str = ""
    init: tuple[str, ...] = ()

    @property
    def ptr_in(self) -> str:
        return self.port.ptr("in")


@dataclass(frozen=True)
class FnView:
    c_name: str
    signature: str
    inputs: list[PortView]
    outputs: list[PortView]
    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int


@dataclass(frozen=True)
class CtrlView:
    c_name: str
    inputs: list[PortView]
    outputs: list[PortView]
    memory: list[PortView]
    arg_ptrs: list[str]
    res_ptrs: list[str]

    @property
    def check_outs(self) -> list[str]:
        """Everything the step checks for finiteness after the kernel: outputs, then next memory."""
        return [p.ptr("out") for p in self.outputs] + [f"next_{m.name}" for m in self.memory]

    @property
    def check_sizes(self) -> list[int]:
        return [p.size for p in self.outputs] + [m.size for m in self.memory]


@dataclass(frozen=True)
class Rendered:
    name: str
    f: FnView
    c: CtrlView | None
    kernel: str
    entry: str
    meta: dict


def c_real(x: float, macro: str) -> str:
    """A C expression of ``x`` in the model's precision (``SIXTRACK_LIT(0.5)``, ``NAN``, ``-INFINITY``)."""
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    text = repr(x)
    return f"{macro}_LIT({text if ('.' in text or 'e' in text) else text + '.0'})"


def comment_text(text: str) -> str:
    """``text`` safe inside a C block comment on one line: no comment delimiters, trigraphs, line breaks or
    control characters (a name from a URDF must not end the comment and reach the compiler)."""
    text = re.sub(r"[\x00-\x1f\x7f]", " ", text)
    for bad, good in (("*/", "* /"), ("/*", "/ *"), ("??", "? ?"), ("\\", "\\ ")):
        while bad in text:
            text = text.replace(bad, good)
    return text


def _signature(fn: ca.Function, ins: list[Port], outs: list[Port]) -> str:
    def fmt(p: Port) -> str:
        return f"{p.name}[{p.rows}x{p.cols}]" if p.is_matrix else f"{p.name}[{p.size}]"

    return f"({', '.join(map(fmt, ins))}) -> ({', '.join(map(fmt, outs))})"


def _ctrl_view(ctrl: Controller, c_name: str, ins: list[Port], outs: list[Port], real: str, macro: str) -> CtrlView:
    step_in, step_out, mem = split_step(ins, outs, ctrl.memory)
    next_of = {v: k for k, v in ctrl.memory.items()}
    memory = []
    for p in mem:
        init = ctrl.initial.get(p.name, [0.0] * p.size)
        if len(init) != p.size:
            raise ValueError(f"controller '{ctrl.name}': initial '{p.name}' has {len(init)} values, needs {p.size}")
        memory.append(PortView(p, p.c_decl(real), init=tuple(c_real(v, macro) for v in init)))
    return CtrlView(
        c_name=c_name,
        inputs=[PortView(p, p.c_decl(real)) for p in step_in],
        outputs=[PortView(p, p.c_decl(real), safe=c_real(ctrl.safe_output.get(p.name, 0.0), macro)) for p in step_out],
        memory=memory,
        arg_ptrs=[p.ptr("mem") if p.name in ctrl.memory else p.ptr("in") for p in ins],
        res_ptrs=[f"next_{next_of[p.name]}" if p.name in next_of else p.ptr("out") for p in outs],
    )


def model_views(model: ModelDef, digest: str, tools: dict, progress) -> tuple[dict, list[Rendered]]:
    """Template context of the model and one view per function (kernels emitted here)."""
    name = model.name
    real, macro = f"{name}_real", name.upper()
    controllers = {c.function.name(): c for c in model.controllers}
    fns = model.all_functions()
    views: list[Rendered] = []
    ctrl_meta = {}
    for k, fn in enumerate(fns, 1):
        progress(f"{name}: [{k}/{len(fns)}] {fn.name()}")
        c_name = f"{name}_{fn.name()}"
        rm = row_major(fn)
        ins, outs = ports(fn)
        kernel = make_kernel(rm, f"{c_name}_", real, macro)
        fv = FnView(
            c_name=c_name,
            signature=_signature(fn, ins, outs),
            inputs=[PortView(p, p.c_decl(real)) for p in ins],
            outputs=[PortView(p, p.c_decl(real)) for p in outs],
            sz_arg=max(1, rm.sz_arg()),
            sz_res=max(1, rm.sz_res()),
            sz_iw=max(1, rm.sz_iw()),
            sz_w=max(1, kernel.work),
        )
        ctrl = controllers.get(fn.name())
        cv = _ctrl_view(ctrl, c_name, ins, outs, real, macro) if ctrl else None
        meta = {
            "c_name": c_name,
            "inputs": [p.to_json() for p in ins],
            "outputs": [p.to_json() for p in outs],
            "work": {
                "sz_arg": rm.sz_arg(),
                "sz_res": rm.sz_res(),
                "sz_iw": rm.sz_iw(),
                "sz_w": kernel.work,
            },
            "n_instructions": rm.n_instructions(),
        }
        if ctrl:
            ctrl_meta[ctrl.name] = {
                "function": fn.name(),
                "c_step": f"{c_name}_step",
                "memory": dict(ctrl.memory),
                "initial": {k2: list(v) for k2, v in ctrl.initial.items()},
                "safe_output": dict(ctrl.safe_output),
            }
        views.append(Rendered(fn.name(), fv, cv, kernel.code, kernel.entry, meta))
    ctx = {
        "model": name,
        "MODEL": macro,
        "doc": comment_text(model.doc),
        "coordinates": {k: [comment_text(n) for n in names] for k, names in sorted(model.coordinates.items())},
        "source_hash": digest,
        "tools": tools,
        "math": MATH_FUNCS,
        "functions": [v.f for v in views],
        "controllers": [v.c for v in views if v.c],
        "controller_meta": ctrl_meta,
        "status_rows": [(f"#define {macro}_{s.name} {s.value}", s.comment) for s in statuses(model)],
    }
    return ctx, views


def statuses(model: ModelDef) -> tuple[Status, ...]:
    """The statuses the model's generated code returns: a step's only with a controller."""
    return tuple(s for s in MODEL_STATUSES if model.controllers or not s.controllers_only)
