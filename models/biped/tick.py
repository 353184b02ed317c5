"""The ports of the biped's hand-written C tick (``c/biped_wbc.c``), declared once.

Generation renders them into ``biped_wbc_ports.h`` (the out structs and the sizes, included by
``biped_wbc.h``), and the simulation builds its ctypes structs from the same declaration. The sizes
come from the model: the joints from the URDF, the QP's variables as the whole-body QP defines them
(:class:`models.biped.wbc.WBC`: ``dv`` and the soles' contact wrenches).
"""

from __future__ import annotations

from dataclasses import dataclass

from base.contract import FIRST_OWN_STATUS, INT, REAL, Const, CStruct, Field, Header
from base.errors import BadValueError
from models.biped.wbc import WBC

HEADER = "biped_wbc_ports.h"
#: The tick's own status after a failed solve (the first above the generated code's).
FALLBACK = FIRST_OWN_STATUS
#: ``biped_wbc_out.state``: what the tick saw of the state it controlled (CoM, its velocity, the DCM's x and y).
STATE_LAYOUT: tuple[tuple[str, int], ...] = (("com", 3), ("com_vel", 3), ("dcm", 2))


@dataclass(frozen=True)
class TickPorts:
    """The out structs of ``biped_wbc_step`` and ``biped_ik_step`` and the constants they use."""

    consts: tuple[Const, ...]
    wbc_out: CStruct
    ik_out: CStruct

    def const(self, name: str) -> int:
        """A constant's value by its C name without the ``BIPED_WBC_`` prefix (``"NX"``)."""
        return int({c.name: c.value for c in self.consts}[f"BIPED_WBC_{name}"])

    @property
    def nq(self) -> int:
        return self.const("NQ")

    @property
    def nv(self) -> int:
        return self.const("NV")

    @property
    def nj(self) -> int:
        return self.const("NJ")

    @property
    def nx(self) -> int:
        return self.const("NX")

    @property
    def nm(self) -> int:
        return self.const("NM")

    def header(self) -> Header:
        return Header(
            HEADER,
            "The out structs of the control ticks declared in biped_wbc.h (models/biped/tick.py, model.urdf).",
            prefix="biped",
            literal="BIPED_LIT",
            includes=("biped_real.h",),
            consts=self.consts,
            structs=(self.wbc_out, self.ik_out),
        )


def check(manifest: dict) -> None:
    """Raise :class:`BadValueError` unless the generated functions of ``manifest`` have the sizes its
    tick header declares (a library generated from another URDF would write past the structs' ends)."""
    fns = manifest["functions"]
    declared = manifest["contract"]["headers"][HEADER]["consts"]

    def size(fn: str, kind: str, port: str) -> int:
        return int(next(p for p in fns[fn][kind] if p["name"] == port)["shape"][0])

    seen = {
        "NQ": size("wbc_qp", "inputs", "q"),
        "NV": size("wbc_qp", "inputs", "v"),
        "NJ": size("wbc_qp", "inputs", "tau_prev"),
        "NX": size("wbc_qp", "outputs", "H"),
        "NM": size("wbc_qp", "outputs", "A"),
        "NSTATE": size("wbc_qp", "outputs", "state"),
    }
    want = {k: declared[f"BIPED_WBC_{k}"] for k in seen}
    wrong = [f"{k} {v} (the tick declares {want[k]})" for k, v in seen.items() if v != want[k]]
    if wrong:
        raise BadValueError(f"{manifest['model']}: the generated wbc_qp has {', '.join(wrong)}: regenerate")


def declare(nq: int, nv: int, nj: int, nx: int, nm: int) -> TickPorts:
    """The ports for a biped of ``nj`` joints (``nq``, ``nv`` its configuration and velocity sizes) whose
    whole-body QP has ``nx`` variables and ``nm`` constraint rows."""
    n_state = sum(n for _, n in STATE_LAYOUT)
    c = {
        "NQ": Const("BIPED_WBC_NQ", nq, f"configuration: base position (3), quaternion (4), joints ({nj})"),
        "NV": Const("BIPED_WBC_NV", nv, f"velocities: base twist (6), joint rates ({nj})"),
        "NJ": Const("BIPED_WBC_NJ", nj, "actuated joints"),
        "NX": Const("BIPED_WBC_NX", nx, f"QP variables: dv ({nv}) and the soles' wrenches ({nx - nv})"),
        "NM": Const("BIPED_WBC_NM", nm, "QP rows: base dynamics (6), torques, cone faces, wrenches"),
        "NSTATE": Const("BIPED_WBC_NSTATE", n_state, ", ".join(f"{k} ({n})" for k, n in STATE_LAYOUT)),
        "FALLBACK": Const("BIPED_WBC_FALLBACK", FALLBACK, "the QP failed: fallback torques written"),
    }
    wbc_out = CStruct(
        "biped_wbc_out",
        (
            Field("tau", REAL, c["NJ"], "joint torques to apply"),
            Field("x", REAL, c["NX"], "the solution (zeros after a fallback)"),
            Field("state", REAL, c["NSTATE"], "the CoM, its velocity and the DCM (x, y) as the controller saw them"),
            Field("qp_status", INT, None, "rg_qp status (0 ok)"),
            Field("qp_iterations", INT, None, "rg_qp iterations of this solve (0 if none ran)"),
        ),
        "biped_wbc_step's output",
    )
    ik_out = CStruct(
        "biped_ik_out",
        (
            Field("q_d", REAL, c["NQ"], "the planned configuration after this tick"),
            Field("v_d", REAL, c["NV"], "the planned velocities of this tick"),
            Field("qp_status", INT, None, "rg_qp status (0 ok)"),
            Field("qp_iterations", INT, None, "rg_qp iterations of this solve (0 if none ran)"),
        ),
        "biped_ik_step's output",
    )
    return TickPorts(tuple(c.values()), wbc_out, ik_out)


def ports(wbc: WBC) -> TickPorts:
    """The ports of the tick that solves ``wbc``'s QP."""
    return declare(wbc.fb.nq, wbc.nv, wbc.nj, wbc.n, wbc.m)
