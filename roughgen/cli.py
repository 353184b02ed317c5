"""The ``roughgen`` command line: list, generate, build, eval, deploy, run-target, bench, report."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from base import paths
from base.errors import BUG_EXIT, RoughgenError
from base.project import outside_any_project
from base.say import say

#: Logged ticks ``run-target`` replays by default: the biped's walk from the end of the drop onto its
#: soles, through the first touch-down (where the warm set changes and the QP iterates most).
REPLAY_TICKS = 400
#: The exit status when the machine refuses (a full disk, a folder not writable): ``EX_IOERR``.
OS_ERROR_EXIT = 74


class UserError(RoughgenError):
    """A problem the user can fix; printed as one line, exit status 2."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that every staged write is undone on the way out."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def _models(name: str | None) -> list[str]:
    from codegen.registry import model_names

    known = model_names()
    if name is None:
        return known
    if name not in known:
        raise UserError(f"unknown model '{name}' (known: {', '.join(known) or 'none'})")
    return [name]


#: The builds whose code ``roughgen list`` reads its floating-point figures from, when built and fresh.
FIGURE_BUILDS = (("host", "double", False), ("cortex-m4", "single", True))


def _built_figures(model: str, c_names: list[str]) -> dict[str, dict]:
    """Per build of :data:`FIGURE_BUILDS` that is built from the current sources: each function's
    floating-point instructions and maths library calls (:mod:`codegen.objstats`)."""
    from codegen.build import BuildError
    from codegen.objstats import library_figures
    from codegen.targets.cortex_m4.build import m4_library
    from codegen.targets.host.build import host_library

    out: dict[str, dict] = {}
    for label, precision, arm in FIGURE_BUILDS:
        try:
            lib = m4_library(model, precision) if arm else host_library(model, precision)
            if lib.fresh():
                out[label] = library_figures([lib.out], c_names, arm=arm)
        except BuildError:  # a missing tool: no figures from that build
            continue
    return out


def cmd_list(args: argparse.Namespace) -> int:
    from codegen.generate import read_manifest

    data: dict[str, dict] = {}
    unbuilt: set[str] = set()
    for name in _models(None):
        manifest = read_manifest(name)
        if manifest is None:
            data[name] = {"generated": False}
            continue
        c_names = {fn: m["c_name"] for fn, m in manifest["functions"].items()}
        built = _built_figures(name, list(c_names.values()))
        unbuilt |= {label for label, _, _ in FIGURE_BUILDS if label not in built}
        data[name] = {
            "generated": True,
            "doc": manifest["doc"],
            "functions": {
                fn: {
                    "inputs": m["inputs"],
                    "outputs": m["outputs"],
                    "ops": m["n_instructions"],
                    "fp": {label: {"fp": f[c_names[fn]].fp, "libm": f[c_names[fn]].libm} for label, f in built.items()},
                }
                for fn, m in manifest["functions"].items()
            },
            "controllers": manifest["controllers"],
            "coordinates": manifest.get("coordinates", {}),
        }
    if args.json:
        print(json.dumps(data, indent=2, sort_keys=True))
        return 0
    for name, d in data.items():
        if not d["generated"]:
            print(f"{name}: not generated (run `roughgen generate {name}`)")
            continue
        print(f"{name}: {d['doc']}")
        for fn, m in d["functions"].items():
            ins = ", ".join(f"{p['name']}[{p['shape'][0]}x{p['shape'][1]}]" for p in m["inputs"])
            outs = ", ".join(f"{p['name']}[{p['shape'][0]}x{p['shape'][1]}]" for p in m["outputs"])
            figures = "".join(
                f"  {label} fp={f['fp']}" + "".join(f" {k}={v}" for k, v in sorted(f["libm"].items()))
                for label, f in m["fp"].items()
            )
            print(f"  {fn}({ins}) -> ({outs})  ops={m['ops']}{figures}")
        for c, m in d["controllers"].items():
            print(f"  controller {c}: {m['c_step']}() memory={list(m['memory'])}")
        for port, names in d["coordinates"].items():
            print(f"  {port} = [{', '.join(names)}]")
    print(
        "ops: the CasADi graph's instructions; fp: floating-point instructions in the built code of "
        + ", ".join(f"{label} ({precision})" for label, precision, _ in FIGURE_BUILDS)
        + ", with its calls into the maths library"
        + (f"; not built from the current sources: {', '.join(sorted(unbuilt))} (`roughgen build`)" if unbuilt else "")
    )
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    from base.owned import recover_locked
    from codegen import registry
    from codegen.generate import generate

    t0 = time.perf_counter()
    if not args.check:  # an interrupted run left a swap half done: put it back first, and say so
        for name in recover_locked(registry.models_dir()):
            say(f"models/{name}: put back as it was before an interrupted `generate --urdf`")
        for name in recover_locked(paths.generated_dir()):
            say(f"generated/{name}: put back as it was before an interrupted `generate`")
    if args.urdf or args.name:
        if args.model or args.check:
            raise UserError("--urdf makes a model: give it no MODEL and no --check")
        reports = _generate_urdf(args)
    else:
        reports = generate(_models(args.model), check=args.check, force=args.force, progress=say)
    for r in reports:
        print("\n".join(r.lines()))
    print(f"({time.perf_counter() - t0:.2f} s)")
    stale = [r for r in reports if r.status.startswith("stale")]
    if stale:
        say("generated/ is stale: run `roughgen generate`")
        return 1
    return 0


def _generate_urdf(args: argparse.Namespace) -> list:
    """``models/<name>/`` from ``--urdf``, then its ``generated/<name>/``: both or neither (a failure puts
    back the model folder that was there)."""
    from base.owned import Swap
    from codegen import registry
    from codegen.generate import generate
    from codegen.urdf_import import stage_model

    if not (args.urdf and args.name):
        raise UserError("--urdf PATH and --name NAME go together")
    frames = [f.strip() for f in args.frames.split(",") if f.strip()] if args.frames else None
    with Swap() as swap:
        urdf = Path(args.urdf)
        folder = registry.models_dir()
        stage_model(
            swap,
            folder,
            args.name,
            urdf,
            frames,
            force=args.force,
            base=args.base,
            mend_inertia=args.mend_inertia,
            allow_massless=args.allow_massless,
            say=say,
        )
        swap.commit()
        return generate([args.name], force=True, progress=say)


def cmd_init(args: argparse.Namespace) -> int:
    from codegen.init import init

    folder = init(Path(args.dir), args.name)
    print(f"a roughgen project in {folder}: its models in {folder / 'models'}")
    print(f"next: cd {folder} && roughgen generate && roughgen build && pytest")
    return 0


def cmd_build(args: argparse.Namespace) -> int:
    from codegen.generate import is_stale
    from codegen.targets.registry import build_models, target

    target(args.target)  # an unknown target is refused before anything is said or built
    names = _models(args.model)
    for name in names:
        why = is_stale(name)
        if why is not None:
            say(f"note: generated/{name} is stale ({why}): building it as it is; `roughgen generate` updates it")
    say(f"building {', '.join(names)} for {args.target} ({args.precision})")
    for out in build_models(names, args.target, args.precision, progress=say):
        print(out)
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from roughgen.evaluate import evaluate, non_finite, parse_inputs

    inputs = parse_inputs(args.inputs)
    (model,) = _models(args.model)
    outputs = evaluate(model, args.function, inputs, args.backend, args.precision)
    print(json.dumps(outputs, allow_nan=False))
    bad = non_finite(outputs)
    if bad:
        say(f"roughgen: {', '.join(bad)}: non-finite values (written as null)")
        return 3
    return 0


def cmd_deploy(args: argparse.Namespace) -> int:
    from codegen.targets.registry import target

    (model,) = _models(args.model)
    out = target(args.target).deploy(model, Path(args.out), precision=args.precision, force=args.force)
    print(out)
    return 0


def cmd_run_target(args: argparse.Namespace) -> int:
    from codegen.targets.registry import target
    from sim.robots import ROBOTS

    (model,) = _models(args.model)
    robot = ROBOTS.get(model)
    replay = None
    if args.function is None and args.replay and robot is not None and robot.replay is not None:
        say(f"logging {args.replay} ticks of the {model}'s simulation to replay")
        replay = robot.replay(args.replay)
    report = target("cortex-m4").run(model, vectors=args.vectors, progress=say, replay=replay, function=args.function)
    print(json.dumps(report, indent=2, sort_keys=True))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from bench.harness import run_bench

    models = [m for name in args.model for m in _models(name)] if args.model else None
    result = run_bench(quick=args.quick, progress=say, models=models, scaling=args.scaling)
    print(json.dumps(result, indent=2, sort_keys=True))
    return 0


def cmd_sim(args: argparse.Namespace) -> int:
    from sim.campaign import run_campaigns
    from sim.robots import ROBOTS

    alone = {n: a for r in ROBOTS.values() for n, a in r.alone.items()}
    named = [name for name in args.scenario if name in alone]
    if named:
        if len(args.scenario) > 1:
            raise UserError(f"{named[0]} runs on its own ({alone[named[0]].why})")
        if args.controller:
            raise UserError(f"{named[0]} runs its own controllers: --controller does not apply")
        return alone[named[0]].run(args.jobs)
    checked = sim_scenarios(args.scenario)
    if args.controller and len(checked) > 1:
        raise UserError("--controller names one robot's controllers: give only that robot's scenarios")
    robots = [ROBOTS[name] for name in checked]
    for robot in robots:
        if args.controller and not robot.controllers:
            raise UserError(f"the {robot.name} has one controller: --controller does not apply")
    # each campaign builds its library
    plans = [(r, r.campaign(checked[r.name], args.controller or [], not args.no_snapshots)) for r in robots]
    results = run_campaigns([c for _, c in plans], jobs=args.jobs)
    failed = []
    for (robot, c), res in zip(plans, results, strict=True):
        shown, bad = robot.verdict(res)
        print(json.dumps(shown if len(plans) == 1 else {c.robot: shown}, indent=2))
        failed += bad
    for msg in failed:
        say(f"roughgen: {msg}")
    return 3 if failed else 0


def sim_scenarios(requested: list[str]) -> dict[str, list[str]]:
    """``roughgen sim``'s names to each robot's scenarios (``all``: every robot's), robots in the
    order first named, scenarios in order and once each; an unknown name is a :class:`UserError`."""
    from sim.robots import ROBOTS

    known = {r: [f"{r}-{n}" for n in robot.scenarios] for r, robot in ROBOTS.items()}
    alone = [n for robot in ROBOTS.values() for n in robot.alone]
    by_robot: dict[str, list[str]] = {}
    for name in (n for arg in requested for n in ([f"{r}-all" for r in ROBOTS] if arg == "all" else [arg])):
        robot = name.split("-", 1)[0]
        if robot not in known:
            listed = ", ".join(n for r in ROBOTS for n in (*known[r], f"{r}-all"))
            raise UserError(f"unknown scenario '{name}' (known: {listed}, {', '.join(alone)}, all)")
        by_robot.setdefault(robot, []).append(name)
    return {robot: _scenarios(names, f"{robot}-", known[robot]) for robot, names in by_robot.items()}


def _scenarios(requested: list[str], prefix: str, known: list[str]) -> list[str]:
    """``<prefix><name>`` and ``<prefix>all`` to scenario names, in order, once each."""
    names: list[str] = []
    for name in requested:
        if name == f"{prefix}all":
            names += [k[len(prefix) :] for k in known]
        elif name in known:
            names.append(name[len(prefix) :])
        else:
            raise UserError(f"unknown scenario '{name}' (known: {', '.join([*known, f'{prefix}all'])})")
    return list(dict.fromkeys(names))


def cmd_sweep(args: argparse.Namespace) -> int:
    from sim.sweep import load_sweep
    from sim.sweep_run import replay, run_sweep

    path = Path(args.name) if args.name.endswith(".toml") else paths.root() / "sweeps" / f"{args.name}.toml"
    sweep = load_sweep(path)
    folder = paths.out_dir() / "sweeps" / sweep.name
    if args.replay is not None:
        fresh, stored, same = replay(sweep, folder, args.replay)
        print(json.dumps({"replayed": fresh, "stored": stored}, indent=2, sort_keys=True, default=str))
        if stored is None:
            say(f"roughgen: row {args.replay} was never run: nothing to compare")
            return 0
        say(f"roughgen: row {args.replay} {'replays exactly' if same else 'DIFFERS from the stored row'}")
        return 0 if same else 3
    workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    outcome = run_sweep(sweep, folder, workers=workers, scheduler=args.scheduler, progress=say)
    print(json.dumps(vars(outcome) | {"table": str(outcome.table)}, indent=2))
    return 3 if outcome.failed else 0


def cmd_report(args: argparse.Namespace) -> int:
    if args.started is not None and not 0.0 <= time.time() - args.started < 7 * 86400:
        raise UserError(f"--started {args.started:.0f}: not a time (seconds since the epoch) in the past week")
    from roughgen.report import write_report  # the robots' report sections load the simulators

    print(write_report(args.started))
    return 0


def _int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``lo..hi``, checked before any work."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f"{n} is not in {lo}..{hi}")
        return n

    return parse


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="roughgen", description=__doc__)
    p.add_argument("--debug", action="store_true", help="on a bug, print its traceback here too")
    sub = p.add_subparsers(dest="command", required=True)

    def add(name: str, fn: Callable[[argparse.Namespace], int], help_: str) -> argparse.ArgumentParser:
        s = sub.add_parser(name, help=help_, description=help_)
        s.set_defaults(func=fn)
        return s

    model_help = "the model's name (see `roughgen list`)"
    s = add("init", cmd_init, "write a project of your own (roughgen.toml, an example model, its tests) in DIR")
    s.add_argument("dir", help="a new or empty folder outside the roughgen checkout")
    s.add_argument("--name", help="the project's name (default: the folder's)")
    s = add("list", cmd_list, "models, functions and signatures")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s = add("generate", cmd_generate, "generate C into generated/<model>/")
    s.add_argument("model", nargs="?", help="only this model (default: every model)")
    s.add_argument("--check", action="store_true", help="fail if generated/ is stale; write nothing")
    s.add_argument(
        "--force",
        action="store_true",
        help="regenerate even when up to date, replacing files edited by hand; with --urdf, replace models/NAME",
    )
    s.add_argument("--urdf", help="make models/NAME/ from this URDF (its dynamics, frames and CoM) and generate it")
    s.add_argument("--name", help="the URDF model's name (its C prefix)")
    s.add_argument("--frames", help="comma-separated link names for the frame functions (default: leaf links)")
    s.add_argument(
        "--base",
        choices=["fixed", "floating"],
        help="with --urdf: the robot's base (default: fixed when the root link is 'world' or has no mass)",
    )
    s.add_argument(
        "--mend-inertia",
        action="store_true",
        help="with --urdf: move bodies whose inertia is unphysical beyond rounding to the nearest physical one "
        "(each change printed; written to frames.toml)",
    )
    s.add_argument(
        "--allow-massless",
        action="store_true",
        help="with --urdf: accept bodies without mass (written to frames.toml; the mass matrix may be singular)",
    )
    s = add("build", cmd_build, "compile generated C")
    s.add_argument("model", nargs="?", help="only this model (default: every model)")
    s.add_argument("--target", default="host", help="host, cortex-m4, or any target of the registry (default host)")
    s.add_argument("--precision", choices=["double", "single"], default="double", help="default double")
    s = add("eval", cmd_eval, "evaluate one function (CasADi or generated C)")
    s.add_argument("model", help=model_help)
    s.add_argument("function", help="the function's name (see `roughgen list`)")
    s.add_argument(
        "--inputs",
        required=True,
        help="JSON object of finite numbers, e.g. '{\"theta\": [0, 0, ...]}', or @FILE holding one (a matrix: "
        "nested rows or flat, row-major)",
    )
    s.add_argument("--backend", choices=["casadi", "c"], default="casadi", help="default casadi")
    s.add_argument("--precision", choices=["double", "single"], default="double", help="of the C (default double)")
    s = add("deploy", cmd_deploy, "write a self-contained Cortex-M4 project folder")
    s.add_argument("model", help=model_help)
    s.add_argument("--target", default="cortex-m4", help="a target with deploy folders (default cortex-m4)")
    s.add_argument("--out", required=True, help="a new or empty folder, or an earlier deploy's (replaced)")
    s.add_argument("--precision", choices=["double", "single"], default="single", help="default single")
    s.add_argument("--force", action="store_true", help="replace an earlier deploy's folder even if edited")
    s = add("run-target", cmd_run_target, "run golden vectors under QEMU and compare with the host")
    s.add_argument("model", help=model_help)
    s.add_argument("--vectors", type=_int_in(1, 500), default=50, help="golden input vectors, 1..500 (default 50)")
    s.add_argument(
        "--replay",
        type=_int_in(0, 2000),
        default=REPLAY_TICKS,
        help=f"then this many consecutive ticks logged in the robot's simulation, in order (warm-started as on "
        f"the robot), 0..2000 (default {REPLAY_TICKS}; robots without such a log: none)",
    )
    s.add_argument(
        "--function",
        help="run this generated function on its own golden vectors instead of the step (no replay)",
    )
    s = add("bench", cmd_bench, "time generated C vs CasADi vs numpy; writes out/bench.json")
    s.add_argument("--quick", action="store_true", help="fewer repetitions; Pinocchio only if its harness is built")
    s.add_argument(
        "--model", action="append", help="only this model (repeatable); its entries replace those in out/bench.json"
    )
    s.add_argument(
        "--scaling",
        action="store_true",
        help="also the scaling table: robots of 6 to 66 velocities against Pinocchio (minutes)",
    )
    s = add(
        "sim", cmd_sim, "run closed-loop scenarios in PyBullet (sixtrack-trench, rover-all, all, sixtrack-spread, ...)"
    )
    s.add_argument("scenario", nargs="+", help="scenario names, ROBOT-all, all, sixtrack-tune or sixtrack-spread")
    s.add_argument("--controller", action="append", help="controller (rover: variant); repeatable; default: all")
    s.add_argument("--jobs", type=_int_in(1, 64), default=2, help="parallel runs, 1..64 (default 2)")
    s.add_argument("--no-snapshots", action="store_true", help="skip the rendered snapshots")
    s = add("sweep", cmd_sweep, "run a robustness sweep (sweeps/NAME.toml) on Dask; rows in out/sweeps/NAME/")
    s.add_argument("name", help="a sweep of sweeps/ (or a path to its .toml)")
    s.add_argument("--workers", type=_int_in(0, 256), help="local worker processes (default: one per core; 0: serial)")
    s.add_argument("--scheduler", help="an existing Dask scheduler's address (tcp://host:port) instead")
    s.add_argument("--replay", type=_int_in(0, 10**7), help="run row ROW again here and compare with the stored one")
    s = add("report", cmd_report, "write out/report.md from what is in out/")
    s.add_argument("--started", type=float, help="when the demo began (seconds since the epoch): its duration")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():  # SIGTERM unwinds like Ctrl-C: swaps undone
        signal.signal(signal.SIGTERM, _terminate)
    try:
        if args.func is not cmd_init and outside_any_project():
            say(f"note: no roughgen.toml here or above: working on roughgen's own checkout ({paths.install_root()})")
        code: int = args.func(args)
        sys.stdout.flush()
        return code
    except RoughgenError as exc:
        say(f"roughgen: error: {exc}")
        return exc.exit_code
    except BrokenPipeError:
        return _closed_pipe()
    except OSError as exc:  # the machine's answer (a full disk, a folder not writable): the user's to fix
        say(f"roughgen: error: {exc}")
        return OS_ERROR_EXIT
    except Terminated:
        say("roughgen: terminated (what was being written is left as it was)")
        return 143
    except KeyboardInterrupt:
        say("roughgen: interrupted (what was being written is left as it was)")
        return 130
    except Exception as exc:
        return _bug(exc, args.debug)


def _bug(exc: Exception, debug: bool) -> int:
    """Anything that is not a :class:`RoughgenError` is roughgen's own fault: one line saying so and where
    the traceback went (``--debug`` prints it too)."""
    text = "".join(traceback.format_exception(exc))
    where = Path(tempfile.gettempdir()) / f"roughgen-bug-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
    try:
        where.write_text(f"roughgen {' '.join(sys.argv[1:])}\n\n{text}")
        told = f"traceback in {where}"
    except OSError as err:
        told = f"the traceback could not be written ({err})"
    if debug:
        sys.stderr.write(text)
    first = str(exc).splitlines()[0] if str(exc) else ""
    say(f"roughgen: bug: {type(exc).__name__}: {first} ({told}; please report it; --debug shows it here)")
    return BUG_EXIT


def _closed_pipe() -> int:
    """The reader of our output went away (``| head``): stop quietly, like a shell tool."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())  # the interpreter's final flush must not fail again
    return 141


if __name__ == "__main__":
    sys.exit(main())
