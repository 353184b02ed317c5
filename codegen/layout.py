"""Signatures of generated functions: names, shapes, row-major dense storage.

The generated C uses dense row-major arrays (``J[18][14]``), the layout a C
reader expects. CasADi stores column-major, so matrix arguments are passed
through a transposing wrapper built symbolically (no copies at run time).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class Port:
    """One named input or output: shape and structural non-zeros."""

    name: str
    rows: int
    cols: int
    nnz: int

    @property
    def size(self) -> int:
        return self.rows * self.cols

    @property
    def is_matrix(self) -> bool:
        return self.rows > 1 and self.cols > 1

    def c_decl(self, real: str) -> str:
        """Struct field declaration (``sixtrack_real J[18][14];``)."""
        if self.is_matrix:
            return f"{real} {self.name}[{self.rows}][{self.cols}];"
        if self.size == 1:
            return f"{real} {self.name};"
        return f"{real} {self.name}[{self.size}];"

    def ptr(self, struct: str) -> str:
        """C expression of a pointer to the first element of this field of ``*struct``."""
        if self.size == 1:
            return f"&{struct}->{self.name}"
        return f"&{struct}->{self.name}" + ("[0][0]" if self.is_matrix else "[0]")

    def to_json(self) -> dict:
        return {"name": self.name, "shape": [self.rows, self.cols], "nnz": self.nnz}

    @classmethod
    def from_json(cls, d: dict) -> Port:
        return cls(d["name"], d["shape"][0], d["shape"][1], d.get("nnz", d["shape"][0] * d["shape"][1]))


def ports(fn: ca.Function) -> tuple[list[Port], list[Port]]:
    """Inputs and outputs of ``fn`` as ports."""
    ins = [Port(fn.name_in(i), *fn.size_in(i), fn.nnz_in(i)) for i in range(fn.n_in())]
    outs = [Port(fn.name_out(i), *fn.size_out(i), fn.nnz_out(i)) for i in range(fn.n_out())]
    return ins, outs


def split_step(ins: list[Port], outs: list[Port], memory: dict[str, str]) -> tuple[list[Port], list[Port], list[Port]]:
    """A controller's step ports: inputs and outputs without memory, and the memory inputs.

    ``memory`` maps each memory input to the output holding its next value.
    """
    nexts = set(memory.values())
    return (
        [p for p in ins if p.name not in memory],
        [p for p in outs if p.name not in nexts],
        [p for p in ins if p.name in memory],
    )


def row_major(fn: ca.Function) -> ca.Function:
    """``fn`` with dense row-major storage of every argument and result."""
    ins, outs = ports(fn)
    syms, args = [], []
    for p in ins:
        s = ca.SX.sym(p.name, p.cols, p.rows) if p.is_matrix else ca.SX.sym(p.name, p.rows, p.cols)
        syms.append(s)
        args.append(s.T if p.is_matrix else s)
    res = fn.call(args)
    dense = [ca.densify(r.T if p.is_matrix else r) for r, p in zip(res, outs, strict=True)]
    # Common subexpressions (e.g. the Gram matrix shared by sigma_min and the DLS solve) computed once.
    return ca.Function(fn.name(), syms, dense, [p.name for p in ins], [p.name for p in outs], {"cse": True})
