"""What a model hands to the code generator: named functions, controllers, sources."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from base.errors import UnknownNameError

#: One call's inputs by name (arrays, or floats for scalars).
Inputs = dict[str, np.ndarray | float]
#: Draws realistic inputs for a function or a controller step.
Sampler = Callable[[np.random.Generator], Inputs]


@dataclass(frozen=True)
class Controller:
    """A function with persistent memory, generated as ``<model>_<name>_step()``.

    ``memory`` maps a memory input name of ``function`` to the output that holds
    its next value. ``safe_output`` gives, per output, the value the step writes
    when its inputs or outputs are not finite (the documented fallback).
    ``sample`` draws realistic step inputs for golden vectors and benchmarks.
    """

    name: str
    function: ca.Function
    memory: dict[str, str]
    initial: dict[str, list[float]] = field(default_factory=dict)
    safe_output: dict[str, float] = field(default_factory=dict)
    #: Draws one realistic set of step inputs (golden vectors, benchmarks, fuzzing seeds).
    sample: Sampler | None = None


@dataclass(frozen=True)
class Probe:
    """A C statement over the tick's ``in`` that the target app times on its own after each tick; it
    must not change the tick's state. ``what`` names it in the report, ``rest`` what the tick does
    besides it; ``decl`` declares what it writes (at file scope)."""

    call: str
    what: str
    decl: str = ""
    rest: str = "the rest of the tick"


@dataclass(frozen=True)
class TargetTick:
    """A hand-written C tick (shipped in ``ModelDef.c_files``) that the target app runs per golden vector.

    ``call`` is a C expression returning the status, over ``in`` (of ``in_type``) and ``out`` (of
    ``out_type``); ``inputs`` are fields of ``in`` filled from each golden row in order and
    ``outputs`` fields of ``out`` printed per tick (name, size). ``init`` runs once before the loop.
    Statuses above 4 are the tick's own (the loop counts them in its last slot, with any unknown code).
    """

    in_type: str
    out_type: str
    call: str
    init: str
    inputs: list[tuple[str, int]]
    outputs: list[tuple[str, int]]
    sample: Sampler
    header: str = ""  # the tick's own header, included by the app after the model's
    #: Timed on its own after each tick, to tell what part of the tick's cost it is.
    probe: Probe | None = None
    #: Per tick counters the app prints after each tick: (name, a C integer expression over ``out``).
    counters: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class ModelDef:
    """A model: its name (the C prefix), functions and controllers."""

    name: str
    functions: list[ca.Function]
    controllers: list[Controller]
    doc: str = ""
    #: Realistic inputs per function name (controllers: step inputs and memory), for the checks that
    #: compare the generated C with CasADi; functions without one get standard normal inputs.
    samplers: dict[str, Sampler] = field(default_factory=dict)
    #: Hand-written C shipped with the generated code (file name -> text), compiled with it: for work
    #: CasADi cannot express, such as a QP solve around a generated function.
    c_files: dict[str, str] = field(default_factory=dict)
    #: For a model without a controller: the tick the Cortex-M4 app runs (``roughgen run-target``).
    target_tick: TargetTick | None = None
    #: What each entry of a vector input means, by input name (e.g. ``{"q": ["base_x", ..., "knee"]}``):
    #: written into the manifest and the generated header, printed by ``roughgen list``.
    coordinates: dict[str, list[str]] = field(default_factory=dict)

    def all_functions(self) -> list[ca.Function]:
        """Plain functions followed by each controller's function."""
        return [*self.functions, *(c.function for c in self.controllers)]

    def function(self, name: str) -> ca.Function:
        """Look up a function (plain or controller) by name."""
        for f in self.all_functions():
            if f.name() == name:
                return f
        known = ", ".join(f.name() for f in self.all_functions())
        raise UnknownNameError(f"model '{self.name}' has no function '{name}' (known: {known})")
