"""``params.toml`` checks: unknown sections and keys, malformed sections, relations between keys.

Each case writes a copy of a model's shipped file with one edit and expects a :class:`ParamError`
whose message names the key; the verbatim copies load.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pytest

from models import biped, rover, sixtrack
from models.biped import load_ik_params
from models.biped import load_params as load_biped
from models.common.params import ParamError
from models.rover.params import load_params as load_rover
from models.sixtrack.params import load_params as load_sixtrack

HERE = {"sixtrack": Path(sixtrack.__file__).parent, "rover": Path(rover.__file__).parent}
HERE["biped"] = Path(biped.__file__).parent
LOADERS: dict[str, list[Callable]] = {
    "sixtrack": [load_sixtrack],
    "rover": [load_rover],
    "biped": [load_biped, load_ik_params],
}


def edited(tmp_path: Path, name: str, pattern: str, replacement: str) -> Path:
    """A copy of ``name``'s params.toml with the one line matching ``pattern`` replaced."""
    text, count = re.subn(pattern, replacement, (HERE[name] / "params.toml").read_text(), count=1, flags=re.M)
    assert count == 1, f"pattern {pattern!r} not found in {name}/params.toml"
    path = tmp_path / "params.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", sorted(LOADERS))
def test_shipped_params_load_from_a_copy(tmp_path, name):
    path = tmp_path / "params.toml"
    path.write_text((HERE[name] / "params.toml").read_text())
    for load in LOADERS[name]:
        assert load(path) == load()


CASES = [
    # unknown keys and sections, with the nearest known name
    ("sixtrack", r"^K = 5.0", "K = 5.0\nKk = 2.0", r"unknown key \[control\] Kk \(did you mean K\?\)$"),
    ("sixtrack", r"^\[limits\]", "[limit]\nspare = 1\n\n[limits]", r"section \[limit\] \(did you mean limits\?\)"),
    ("sixtrack", r"^\[inertia\]", "[colour]\nrgb = [1, 0, 0]\n\n[inertia]", r"unknown section \[colour\]$"),
    ("rover", r"^v_cap_mps = 8.0", "v_cap_mps = 8.0\nv_cap_mph = 9.0", r"\[pfc\] v_cap_mph \(did you mean v_cap_mps\?"),
    ("rover", r"^\[sim\]", "[simm]\nIy_kgm2 = 70.0\n\n[sim]", r"unknown section \[simm\] \(did you mean sim\?\)"),
    ("biped", r"^torso = 5.0", "torso = 5.0\ntorsoo = 5.0", r"unknown key \[weights\] torsoo \(did you mean torso\?\)"),
    ("biped", r"^kd = 1.0", "kd = 1.0\nkdd = 0.1", r"unknown key \[servo\] kdd \(did you mean kd\?\)"),
    # a section that is not one table, a key outside any section
    ("sixtrack", r"^\[geometry\]", "[[geometry]]", r"\[geometry\] must be one table .*\[\[geometry\]\]"),
    ("rover", r"^\[vehicle\]", "[[vehicle]]", r"\[vehicle\] must be one table"),
    ("biped", r"^\[contact\]", "mu = 0.6\n\n[contact]", r"mu = 0.6 is outside any \[section\]"),
    # relations between keys
    ("sixtrack", r"^B_m = 1.3", "B_m = 0.01", r"\[geometry\] B_m = 0.01 must be within 10% of W_m \+ 2 D_m = 1.3"),
    ("sixtrack", r"^B_m = 1.3", "B_m = 1.5", r"B_m = 1.5 must be within"),
    ("sixtrack", r"^D_m = 0.15", "D_m = 0.4", r"B_m = 1.3 must be within 10% of W_m \+ 2 D_m = 1.8"),
    ("sixtrack", r"^K_lat = 4.0", "K_lat = -4.0", r"\[control\] K_lat must be >= 0"),
    ("sixtrack", r"^approach_max_rad = 0.35", "approach_max_rad = 1.6", r"approach_max_rad must be below pi/2"),
    ("sixtrack", r"^rho_max = 0.5", "rho_max = 1.0", r"\[slip\] rho_max must be in \(0, 1\)"),
    ("sixtrack", r"^v_eps_mps = 0.05", "v_eps_mps = 0.8", r"v_eps_mps must be smaller than \[limits\] track_speed_max"),
    ("sixtrack", r"^body_size_m = .*$", "body_size_m = [1.6, 0.0, 0.35]", r"\[inertia\] body_size_m must be three"),
    ("rover", r"^Kd_per_m = 0.8", "Kd_per_m = -0.8", r"\[control\] Kd_per_m must be > 0"),
    ("biped", r"^gain = 20.0", "gain = 1000.0", r"\[ik\] gain \* DT = 1 must be < 1"),
    ("biped", r"^k_dcm = 10.0", "k_dcm = 0.0", r"\[dcm\] k_dcm must be > 0"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "pattern", "replacement", "match"), CASES)
def test_bad_params_raise_naming_the_key(tmp_path, name, pattern, replacement, match):
    path = edited(tmp_path, name, pattern, replacement)
    for load in LOADERS[name]:
        with pytest.raises(ParamError, match=match) as err:
            load(path)
        assert "Traceback" not in str(err.value) and "\n" not in str(err.value)


def test_every_unknown_key_is_reported_on_its_own_line(tmp_path):
    path = edited(tmp_path, "sixtrack", r"^K = 5.0", "K = 5.0\nKk = 2.0\nlambda_mx = 0.1\nzzz = 1")
    with pytest.raises(ParamError) as err:
        load_sixtrack(path)
    assert str(err.value).splitlines() == [
        "params.toml: unknown key [control] Kk (did you mean K?)",
        "params.toml: unknown key [control] lambda_mx (did you mean lambda_max?)",
        "params.toml: unknown key [control] zzz",
    ]


def test_the_simulators_section_is_left_to_the_simulator(tmp_path):
    """``[sim]`` is read by ``sim/rover``, not by the controller's loader: it may hold keys of its own."""
    path = edited(tmp_path, "rover", r"^motor_tau_s = 0.3", "motor_tau_s = 0.3\nground_colour = 2")
    assert load_rover(path) == load_rover()
