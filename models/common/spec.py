"""What a model hands to the code generator: named functions, controllers, sources."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from base.contract import Header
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
    """A generated function of the model (``function``, by its name in the model) that the target app
    calls on the tick's ``in`` and times on its own after each tick; it must not change the tick's
    state. ``what`` names it in the report, ``rest`` what the tick does besides it."""

    function: str
    what: str
    rest: str = "the rest of the tick"


@dataclass(frozen=True)
class TargetTick:
    """A hand-written C tick (shipped in ``ModelDef.c_files``) that the target app runs per golden vector.

    ``step`` is the C function ``int step(const in_type *in, out_type *out)`` returning the tick's
    status, and ``reset`` a ``void reset(void)`` run once before the loop (both by their C names;
    ``reset`` empty: none). With ``guards`` (a function of the model) the generator writes the tick
    itself, ``<model>_tick``: one call of that function, guarded as a controller step is;
    ``inputs`` are fields of ``in`` filled from each golden row in order and ``outputs`` fields of
    ``out`` printed per tick (name, size). Statuses from :data:`base.contract.FIRST_OWN_STATUS` up are
    the tick's own (the loop counts them in its last slot, with any unknown code).
    """

    in_type: str
    out_type: str
    step: str
    reset: str
    inputs: list[tuple[str, int]]
    outputs: list[tuple[str, int]]
    sample: Sampler
    header: str = ""  # the tick's own header, included by the app after the model's
    #: Timed on its own after each tick, to tell what part of the tick's cost it is.
    probe: Probe | None = None
    #: Integer fields of ``out`` the app prints after each tick (the QP's iterations).
    counters: tuple[str, ...] = ()
    #: Parts of the tick timed inside it, by name and the C expression of the part's cycles in the tick
    #: just run (the QP solver's parts, with the target's cycle counter); the report gives them beside
    #: the probe.
    parts: tuple[tuple[str, str], ...] = ()
    #: A function of the model the generated tick ``<model>_tick`` calls, guarded (see above).
    guards: str = ""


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
    #: Headers of constants and ports that the hand-written C reads, declared as data: rendered beside
    #: the generated code and written into the manifest, which the Python side reads them from.
    headers: list[Header] = field(default_factory=list)
    #: Parts of roughgen's runtime C the hand-written C needs (keys of
    #: :data:`base.contract.RUNTIME_PARTS`, such as ``"rg_qp"``), shipped with the generated code.
    runtime_parts: tuple[str, ...] = ()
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
