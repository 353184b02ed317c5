"""What the last baseline tune chose (``sim/sixtrack/tune.json``), for the runs; the tune itself is
:mod:`sim.sixtrack.tune`."""

from __future__ import annotations

import json
from pathlib import Path

from base.errors import RoughgenError

#: The tune's result, read by the runs and the report; rewritten by ``roughgen sim sixtrack-tune``.
RESULT = Path(__file__).resolve().parent / "tune.json"
BASELINES = ("decoupled", "manual")


def chosen_speeds(path: Path = RESULT) -> dict[str, float]:
    """The baseline speeds of the last tune, by baseline; a clear error if there is none."""
    try:
        chosen = json.loads(path.read_text())["chosen_speed"]
    except (OSError, ValueError, KeyError) as exc:
        raise RoughgenError(f"{path}: no baseline tune result ({exc}); run `roughgen sim sixtrack-tune`") from exc
    missing = [c for c in BASELINES if not isinstance(chosen.get(c), (int, float))]
    if missing:
        raise RoughgenError(f"{path}: no speed chosen for {', '.join(missing)}; run `roughgen sim sixtrack-tune`")
    return {c: float(chosen[c]) for c in BASELINES}


def chosen_lookahead(path: Path = RESULT) -> float:
    """The decoupled tracker's look-ahead of the last tune; a clear error if there is none."""
    try:
        chosen = json.loads(path.read_text())["lookahead"]["chosen"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RoughgenError(f"{path}: no look-ahead tune result ({exc}); run `roughgen sim sixtrack-tune`") from exc
    if not isinstance(chosen, (int, float)):
        raise RoughgenError(f"{path}: no look-ahead chosen for the decoupled tracker; run `roughgen sim sixtrack-tune`")
    return float(chosen)
