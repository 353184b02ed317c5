"""DCM walking planner: footholds, DCM / CoM / VRP consistency, continuity, swing feet, weight share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from base.errors import BadValueError
from sim.biped.dcm import FOOT_LENGTH, FOOT_WIDTH, Gait, Plan, plot

DT = 1e-3
EPS = np.finfo(float).eps

CASES = {
    "default": (Gait(), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0)),
    "one-step": (Gait(steps=1), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0)),
    "two-steps": (Gait(steps=2), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0)),
    "quick": (
        Gait(steps=7, stride=0.2, period=0.8, ds_fraction=0.3, z_com=0.85, t_start=0.8, t_end=1.2),
        (0.0, 0.1, 0.0),
        (0.0, -0.1, 0.0),
    ),
    "offset-start": (Gait(), (0.5, 1.12, 0.0), (0.45, 0.9, 0.0)),
}


@dataclass
class Samples:
    plan: Plan
    t: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    dcm: np.ndarray
    dcm_vel: np.ndarray
    vrp: np.ndarray
    feet: dict[str, np.ndarray]
    feet_vel: dict[str, np.ndarray]
    contact: np.ndarray
    share: np.ndarray
    phase: list[str]
    step: np.ndarray


def _sample(plan: Plan) -> Samples:
    t, refs = plan.sample(DT)
    return Samples(
        plan=plan,
        t=t,
        com=np.array([r.com for r in refs]),
        com_vel=np.array([r.com_vel for r in refs]),
        com_acc=np.array([r.com_acc for r in refs]),
        dcm=np.array([r.dcm for r in refs]),
        dcm_vel=np.array([r.dcm_vel for r in refs]),
        vrp=np.array([r.vrp for r in refs]),
        feet={f: np.array([r.feet[f][0] for r in refs]) for f in "lr"},
        feet_vel={f: np.array([r.feet[f][1] for r in refs]) for f in "lr"},
        contact=np.array([r.contact for r in refs]),
        share=np.array([r.support_share for r in refs]),
        phase=[r.phase for r in refs],
        step=np.array([r.step_index for r in refs]),
    )


@pytest.fixture(scope="module", params=list(CASES))
def run(request: pytest.FixtureRequest) -> Samples:
    gait, left, right = CASES[request.param]
    return _sample(Plan(gait, np.array(left), np.array(right)))


@pytest.fixture(scope="module")
def default() -> Samples:
    return _sample(Plan(Gait()))


def _central(y: np.ndarray) -> np.ndarray:
    return (y[2:] - y[:-2]) / (2.0 * DT)


def _fd_tolerance(y: np.ndarray) -> float:
    """Bound on the central-difference error: h^2/6 max|y'''| (from third differences, doubled) plus round-off."""
    third = np.abs(np.diff(y, 3, axis=0)).max() / DT**3
    return 2.0 * DT**2 / 6.0 * third + 8.0 * EPS * np.abs(y).max() / DT


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points, Andrew's monotone chain."""
    pts = sorted(map(tuple, points))

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and _cross(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _inside(hull: np.ndarray, points: np.ndarray, margin: float = 1e-9) -> np.ndarray:
    """Which of the 2-D ``points`` lie inside the counter-clockwise ``hull``."""
    edges = np.roll(hull, -1, axis=0) - hull
    return np.all(_cross(edges[None], points[:, None, :] - hull[None]) >= -margin, axis=1)


def _corners(centre: np.ndarray) -> np.ndarray:
    dx, dy = 0.5 * FOOT_LENGTH, 0.5 * FOOT_WIDTH
    return centre[:2] + np.array([[dx, dy], [dx, -dy], [-dx, -dy], [-dx, dy]])


def test_footholds_follow_the_stride_convention() -> None:
    plan = Plan(Gait())
    feet = [f for f, _ in plan.footholds]
    points = np.array([p for _, p in plan.footholds])
    assert feet == ["r", "l", "r", "l", "r"]
    np.testing.assert_allclose(points[:, 0], [0.3, 0.6, 0.9, 1.2, 1.2])
    np.testing.assert_allclose(points[:, 1], [-0.1, 0.1, -0.1, 0.1, -0.1])
    np.testing.assert_allclose(points[:, 2], 0.0)
    assert plan.duration == pytest.approx(1.0 + 5 * 1.2 - 0.2 * 1.2 + 1.5)
    assert plan.at(plan.duration).com[0] == pytest.approx(1.2)


def test_starts_and_ends_at_rest(run: Samples) -> None:
    plan, g = run.plan, run.plan.gait
    start_mid = 0.5 * (plan.start["l"] + plan.start["r"]) + [0.0, 0.0, g.z_com]
    last_two = [p for _, p in plan.footholds[-2:]] if g.steps > 1 else [plan.start["l"], plan.footholds[0][1]]
    end_mid = 0.5 * (last_two[0] + last_two[1]) + [0.0, 0.0, g.z_com]
    for t, point in ((-0.5, start_mid), (0.0, start_mid), (plan.duration, end_mid), (plan.duration + 3.0, end_mid)):
        ref = plan.at(t)
        for name in ("com", "dcm", "vrp"):
            np.testing.assert_allclose(getattr(ref, name), point, atol=1e-12, err_msg=f"{name} at t={t}")
        for name in ("com_vel", "com_acc", "dcm_vel"):
            np.testing.assert_allclose(getattr(ref, name), 0.0, atol=1e-12, err_msg=f"{name} at t={t}")
        assert ref.phase == "ds" and ref.contact == (True, True) and ref.support_share == 0.5
    for t, point in ((1e-7, start_mid), (plan.duration - 1e-7, end_mid)):
        ref = plan.at(t)
        np.testing.assert_allclose(ref.com, point, atol=1e-9)
        np.testing.assert_allclose(ref.dcm, point, atol=1e-9)
        np.testing.assert_allclose(ref.com_vel, 0.0, atol=1e-9)


def test_dcm_follows_its_vrp_dynamics(run: Samples) -> None:
    w = run.plan.omega
    np.testing.assert_allclose(run.dcm_vel, w * (run.dcm - run.vrp), atol=1e-12)
    fd = _central(run.dcm)
    err = np.abs(fd - w * (run.dcm - run.vrp)[1:-1]).max()
    assert err <= _fd_tolerance(run.dcm), f"d(dcm)/dt vs omega (dcm - vrp): {err:.2e}"
    assert _fd_tolerance(run.dcm) < 1e-4


def test_com_is_consistent_with_dcm_and_vrp(run: Samples) -> None:
    w, z = run.plan.omega, run.plan.gait.z_com
    np.testing.assert_allclose(run.dcm, run.com + run.com_vel / w, atol=1e-12)
    np.testing.assert_allclose(run.com_acc, w**2 * (run.com - run.vrp), atol=1e-10)
    for pos, vel in ((run.com, run.com_vel), (run.com_vel, run.com_acc)):
        err = np.abs(_central(pos) - vel[1:-1]).max()
        assert err <= _fd_tolerance(pos), f"finite-difference derivative off by {err:.2e}"
    ground = run.plan.start["l"][2] * 0.5 + run.plan.start["r"][2] * 0.5
    for y in (run.com, run.dcm, run.vrp):
        np.testing.assert_allclose(y[:, 2], ground + z, atol=1e-12)


def test_trajectories_are_continuous(run: Samples) -> None:
    bounds = {"com": 0.5, "dcm": 1.5, "vrp": 4.0, "com_vel": 2.0, "dcm_vel": 10.0}
    for name, speed in bounds.items():
        jump = np.abs(np.diff(getattr(run, name), axis=0)).max()
        assert jump <= speed * DT, f"{name} moved {jump:.2e} in one {DT} s sample"
    for f in "lr":
        assert np.abs(np.diff(run.feet[f], axis=0)).max() <= 2.0 * DT
        assert np.abs(np.diff(run.feet_vel[f], axis=0)).max() <= 25.0 * DT
    plan = run.plan
    for tb in plan.boundaries:
        before, after = plan.at(tb - 1e-9), plan.at(tb + 1e-9)
        for name in ("com", "com_vel", "com_acc", "dcm", "dcm_vel", "vrp"):
            np.testing.assert_allclose(getattr(before, name), getattr(after, name), atol=1e-6, err_msg=f"{name}@{tb}")
        for f in "lr":
            for k in range(2):
                np.testing.assert_allclose(before.feet[f][k], after.feet[f][k], atol=1e-6, err_msg=f"foot {f}@{tb}")
        assert abs(before.support_share - after.support_share) < 1e-6


def test_vrp_stays_in_the_support_polygon(run: Samples) -> None:
    ground = run.vrp - [0.0, 0.0, run.plan.gait.z_com]
    both = run.contact.all(axis=1)
    assert not both.all()
    for f, side in (("l", 0), ("r", 1)):
        alone = run.contact[:, side] & ~both
        np.testing.assert_allclose(ground[alone], run.feet[f][alone], atol=1e-9, err_msg=f"SS on {f}")
    feet = np.hstack([run.feet["l"], run.feet["r"]])
    for stance in np.unique(feet[both], axis=0):
        rows = both & np.all(feet == stance, axis=1)
        hull = _hull(np.vstack([_corners(stance[:3]), _corners(stance[3:])]))
        ok = _inside(hull, ground[rows, :2])
        assert ok.all(), f"DS VRP outside both feet at t={run.t[rows][~ok][:3]}"


def test_swing_feet_lift_reach_apex_and_land(run: Samples) -> None:
    plan, g = run.plan, run.plan.gait
    last = dict(plan.start)
    for (foot, target), t0, t1 in zip(plan.footholds, plan.lift_off, plan.touch_down, strict=True):
        assert t1 - t0 == pytest.approx(g.t_ss)
        for t, pos in ((t0, last[foot]), (t1, target)):
            ref = plan.at(t)
            np.testing.assert_allclose(ref.feet[foot][0], pos, atol=1e-12)
            np.testing.assert_allclose(ref.feet[foot][1], 0.0, atol=1e-12)
            np.testing.assert_allclose(ref.feet[foot][2][2], 0.0, atol=1e-9)
        mid = plan.at(0.5 * (t0 + t1)).feet[foot][0]
        assert mid[2] == pytest.approx(target[2] + g.step_height)
        inside = (run.t > t0) & (run.t < t1)
        side = 0 if foot == "l" else 1
        assert not run.contact[inside, side].any() and run.contact[inside, 1 - side].all()
        assert run.feet[foot][inside, 2].max() <= target[2] + g.step_height + 1e-12
        assert np.all(np.diff(run.feet[foot][inside, 0]) >= -1e-12)
        last[foot] = target


def test_steps_phases_and_contacts_are_counted(run: Samples) -> None:
    g = run.plan.gait
    assert run.step[0] == 0 and run.step[-1] == g.steps
    assert set(np.diff(run.step)) <= {0, 1}
    phases = [p for i, p in enumerate(run.phase) if i == 0 or p != run.phase[i - 1]]
    expected = ["ds"]
    for k in range(g.steps):
        expected += ["ss-l" if k % 2 == 0 else "ss-r", "ds"]
    assert phases == expected
    for phase, contact in zip(run.phase, run.contact, strict=True):
        assert tuple(contact) == {"ds": (True, True), "ss-l": (True, False), "ss-r": (False, True)}[phase]


def test_support_share_ramps_between_stances(run: Samples) -> None:
    share, phase = run.share, np.array(run.phase)
    assert share[0] == 0.5 and share[-1] == 0.5
    assert np.all(share[phase == "ss-l"] == 1.0) and np.all(share[phase == "ss-r"] == 0.0)
    assert np.all((share >= 0.0) & (share <= 1.0))
    assert np.abs(np.diff(share)).max() < 2.0 * 1.875 * DT / min(
        run.plan.gait.t_ds, run.plan.gait.t_start, run.plan.gait.t_end
    )
    ds = phase == "ds"
    edges = np.flatnonzero(np.diff(ds.astype(int))) + 1
    for chunk in np.split(np.arange(len(share)), edges):
        if ds[chunk[0]]:
            d = np.diff(share[chunk])
            assert np.all(d >= -1e-12) or np.all(d <= 1e-12), "share not monotone in a DS"


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"period": 0.0}, "period"),
        ({"period": -1.2}, "period"),
        ({"ds_fraction": 0.0}, "ds_fraction"),
        ({"ds_fraction": 1.0}, "ds_fraction"),
        ({"ds_fraction": -0.1}, "ds_fraction"),
        ({"steps": 0}, "steps"),
        ({"steps": 2.5}, "steps"),
        ({"z_com": 0.0}, "z_com"),
        ({"t_start": 0.0}, "t_start"),
        ({"step_height": -0.01}, "step_height"),
        ({"early_dcm": 0.0}, "early_dcm"),
        ({"early_lead": float("nan")}, "early_lead"),
        ({"early_margin": -0.01}, "early_margin"),
        ({"early_margin": 0.2}, "early_margin"),
        ({"early_toe": float("nan")}, "early_toe"),
        ({"early_toe": 0.2}, "early_toe"),
        ({"restep_ratio": -1.0}, "restep_ratio"),
        ({"restep_ratio": float("nan")}, "restep_ratio"),
        ({"contact_window": 0.0}, "contact_window"),
        ({"contact_fz": float("nan")}, "contact_fz"),
    ],
)
def test_bad_gait_is_rejected(kwargs: dict[str, float], word: str) -> None:
    with pytest.raises(ValueError, match=word):
        Gait(**kwargs)  # type: ignore[arg-type]


def test_plot_writes_a_png(tmp_path, default: Samples) -> None:
    path = plot(default.plan, tmp_path / "plan" / "dcm.png")
    assert path.exists() and path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_adjusted_step_moves_the_rest_of_the_walk_with_it() -> None:
    """The step adjuster's answer: the step in progress lands elsewhere and later; the later footholds
    move and the later times are delayed as much, the swing foot goes on smoothly from where it was,
    the CoM continues from where it was and the new plan is a DCM plan (xdd = omega^2 (x - r))."""
    plan = Plan(Gait(ds_recover=1.0))  # the plan's double supports kept (checked below)
    t = 1.5  # in the first single support (the right foot swinging)
    k = plan.step_at(t)
    assert k == 0 and plan.step_at(plan.touch_down[0] + 0.01) is None
    land = plan.footholds[0][1][0:2] + np.array([0.12, -0.08])
    new = plan.adjusted(t, land, plan.touch_down[0] + 0.1)
    np.testing.assert_allclose(new.footholds[0][1][0:2], land)
    for (f0, p0), (f1, p1) in zip(plan.footholds[1:], new.footholds[1:], strict=True):
        assert f0 == f1
        np.testing.assert_allclose(p1 - p0, [0.12, -0.08, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.subtract(new.touch_down, plan.touch_down), 0.1, atol=1e-12)
    np.testing.assert_allclose(np.subtract(new.lift_off[1:], plan.lift_off[1:]), 0.1, atol=1e-12)
    assert new.duration == pytest.approx(plan.duration + 0.1)
    before, after = plan.at(t), new.at(t)
    np.testing.assert_allclose(after.com, before.com, atol=1e-12)  # the CoM goes on from where it was
    for a, b in zip(before.feet["r"], after.feet["r"], strict=True):  # and the swing foot too
        np.testing.assert_allclose(a, b, atol=1e-12)
    landed = new.at(new.touch_down[0])
    np.testing.assert_allclose(landed.feet["r"][0][0:2], land, atol=1e-12)
    np.testing.assert_allclose(landed.feet["r"][1], 0.0, atol=1e-12)
    w2 = new.omega**2
    for s in np.linspace(t + 0.01, new.duration - 0.01, 50):
        r = new.at(s)
        np.testing.assert_allclose(r.com_acc, w2 * (r.com - r.vrp), atol=1e-9)
        np.testing.assert_allclose(r.dcm, r.com + r.com_vel / new.omega, atol=1e-12)
    quick = Plan(Gait()).adjusted(t, land, plan.touch_down[0] + 0.1)
    assert quick.lift_off[1] == pytest.approx(quick.touch_down[0] + Gait().ds_recover)
    with pytest.raises(BadValueError, match="single support"):
        plan.adjusted(0.5, land, 2.0)
    with pytest.raises(BadValueError, match="land after"):
        plan.adjusted(t, land, t)


def test_an_adjustment_to_the_plans_own_step_changes_nothing_ahead() -> None:
    plan = Plan(Gait())
    t = 3.0
    k = plan.step_at(t)
    assert k is not None
    same = plan.adjusted(t, plan.footholds[k][1][0:2], plan.touch_down[k])
    for s in np.linspace(t, plan.duration, 40):
        a, b = plan.at(s), same.at(s)
        for name in ("com", "com_vel", "dcm", "vrp"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-9)
        for f in "lr":
            np.testing.assert_allclose(b.feet[f][0], a.feet[f][0], atol=1e-9)


def test_a_recovery_step_from_standing_lands_closes_and_comes_to_rest() -> None:
    """Standing, a recovery step: the references go on from the standing plan's without a jump, the
    foot lands where it was sent when it was told, the other closes beside it, the DCM plan holds
    (xdd = omega^2 (x - r)) and the robot ends at rest over the middle of its new feet."""
    gait = Gait()
    stand = Plan.standing(gait, (0.0, 0.1, 0.0), (0.0, -0.1, 0.0), 4.0)
    t, land = 1.6, np.array([0.25, -0.12])
    new = stand.recovery(t, "r", land, t + 0.1, t + 0.5)
    assert [f for f, _ in new.footholds] == ["r", "l"]
    np.testing.assert_allclose(new.stance[0], stand.start["l"])  # the other foot carries the first step
    np.testing.assert_allclose(new.footholds[1][1][0:2], land + np.array([0.0, 2 * gait.foot_y]))
    assert new.duration >= stand.duration
    before, after = stand.at(t), new.at(t)
    for name in ("com", "com_vel", "dcm", "dcm_vel", "vrp"):
        np.testing.assert_allclose(getattr(after, name), getattr(before, name), atol=1e-9)
    assert after.support_share == pytest.approx(before.support_share)
    landed = new.at(new.touch_down[0])
    np.testing.assert_allclose(landed.feet["r"][0][0:2], land, atol=1e-12)
    assert not new.at(t + 0.3).contact[1] and new.at(t + 0.3).contact[0]
    w2 = new.omega**2
    for s in np.linspace(t + 0.005, new.duration - 0.005, 80):
        r = new.at(s)
        np.testing.assert_allclose(r.com_acc, w2 * (r.com - r.vrp), atol=1e-9)
    end = new.at(new.duration - 1e-3)
    mid = 0.5 * (new.footholds[0][1] + new.footholds[1][1])
    np.testing.assert_allclose(end.com[0:2], mid[0:2], atol=1e-6)
    np.testing.assert_allclose(end.com_vel, 0.0, atol=1e-6)
    left = stand.recovery(t, "l", (0.0, 0.35), t + 0.1, t + 0.5)  # a step to the left: the right foot stands
    np.testing.assert_allclose(left.stance[0], stand.start["r"])
    with pytest.raises(BadValueError, match="standing still"):
        new.recovery(3.5, "l", land, 3.6, 3.9)
    with pytest.raises(BadValueError, match="lift_off"):
        stand.recovery(t, "r", land, t, t + 0.4)
    with pytest.raises(BadValueError, match="foot"):
        stand.recovery(t, "x", land, t + 0.1, t + 0.4)


def test_a_step_lifted_sooner_moves_the_rest_of_the_walk_earlier() -> None:
    """A double support cut short: the next step lifts off when told and lands as much sooner, the
    footholds stay, the references go on from the old plan's without a jump (the weight share too),
    the DCM plan holds after the cut and the foot is still on the ground until it lifts."""
    plan = Plan(Gait())
    t = plan.touch_down[0] + 0.05  # in the double support after the first step
    assert plan.next_step(t) == 1 and plan.next_step(1.5) is None and plan.next_step(0.5) is None
    new = plan.lifted(t, t + 0.02)
    shift = t + 0.02 - plan.lift_off[1]
    assert shift < -0.1
    np.testing.assert_allclose(np.subtract(new.lift_off[1:], plan.lift_off[1:]), shift, atol=1e-12)
    np.testing.assert_allclose(np.subtract(new.touch_down[1:], plan.touch_down[1:]), shift, atol=1e-12)
    assert new.touch_down[0] == plan.touch_down[0] and new.lift_off[0] == plan.lift_off[0]
    for (f0, p0), (f1, p1) in zip(plan.footholds, new.footholds, strict=True):
        assert f0 == f1
        np.testing.assert_array_equal(p0, p1)
    before, after = plan.at(t), new.at(t)
    for name in ("com", "com_vel", "dcm", "dcm_vel", "vrp"):
        np.testing.assert_allclose(getattr(after, name), getattr(before, name), atol=1e-9)
    assert after.support_share == pytest.approx(before.support_share)
    assert all(new.at(t + 0.015).contact) and not new.at(t + 0.05).contact[0]  # the left foot lifts
    w2 = new.omega**2
    for s in np.linspace(t + 0.005, new.duration - 0.005, 60):
        r = new.at(s)
        np.testing.assert_allclose(r.com_acc, w2 * (r.com - r.vrp), atol=1e-9)
    with pytest.raises(BadValueError, match="double support"):
        plan.lifted(1.5, 1.6)
    with pytest.raises(BadValueError, match="lift_off"):
        plan.lifted(t, plan.lift_off[1] + 0.1)


def test_a_restep_lifts_the_foot_that_landed_last_again_and_the_other_closes_beside_it() -> None:
    """In the double support after the first step (the right foot's), the right foot steps again:
    it lifts and lands when told, from where it stood to the new point; the left foot, next before,
    closes beside it after ``ds_recover``; the later footholds move as far as the new step and the
    later times as much later; the references go on without a jump, the plan stays a DCM plan, and
    the right foot carries no weight once it lifts."""
    gait = Gait()
    plan = Plan(gait)
    t = plan.touch_down[0] + 0.1
    land = plan.footholds[0][1][0:2] + np.array([0.05, -0.2])
    new = plan.restepped(t, land, t + 0.02, t + 0.4)
    assert [f for f, _ in new.footholds] == ["r", "r", "l", "r", "l", "r"]
    np.testing.assert_allclose(new.footholds[1][1][0:2], land)
    assert new.footholds[1][1][2] == plan.footholds[0][1][2]
    np.testing.assert_allclose(new.footholds[2][1], new.footholds[1][1] + [0.0, 2.0 * gait.foot_y, 0.0])
    shift = new.footholds[1][1] - plan.footholds[0][1]
    for (f0, p0), (f1, p1) in zip(plan.footholds[2:], new.footholds[3:], strict=True):
        assert f0 == f1
        np.testing.assert_allclose(p1, p0 + shift)
    assert (new.lift_off[1], new.touch_down[1]) == (t + 0.02, t + 0.4)
    assert new.lift_off[2] == pytest.approx(t + 0.4 + gait.ds_recover)
    delay = new.lift_off[2] - plan.lift_off[1]
    np.testing.assert_allclose(np.subtract(new.lift_off[2:], plan.lift_off[1:]), delay, atol=1e-12)
    np.testing.assert_allclose(np.subtract(new.touch_down[2:], plan.touch_down[1:]), delay, atol=1e-12)
    np.testing.assert_allclose(new.stance[1], plan.start["l"])  # it stands on the left foot
    before, after = plan.at(t), new.at(t)
    for name in ("com", "com_vel", "dcm", "dcm_vel", "vrp"):
        np.testing.assert_allclose(getattr(after, name), getattr(before, name), atol=1e-8)
    swing = new.at(t + 0.2)
    assert swing.contact == (True, False) and swing.support_share == pytest.approx(1.0)
    np.testing.assert_allclose(new.at(t + 0.41).feet["r"][0][0:2], land, atol=1e-12)
    w2 = new.omega**2
    for s in np.linspace(t + 0.005, new.duration - 0.005, 60):
        r = new.at(s)
        np.testing.assert_allclose(r.com_acc, w2 * (r.com - r.vrp), atol=1e-9)
    with pytest.raises(BadValueError, match="double support"):
        plan.restepped(1.5, land, 1.6, 1.9)
    with pytest.raises(BadValueError, match="nothing to close"):  # the right foot is due again already
        new.restepped(t, land, t + 0.01, t + 0.4)
    with pytest.raises(BadValueError, match="lift_off"):
        plan.restepped(t, land, t, t + 0.4)


def test_a_step_landed_sooner_keeps_the_later_times() -> None:
    """A step that met the ground early: it lands on its foothold when told, the later footholds and
    times stay, the CoM goes on from where it was, the new plan is a DCM plan and both feet are on
    the ground at once."""
    plan = Plan(Gait())
    td = plan.touch_down[1]
    t = td - 0.05  # the left foot (the second step) is about to land
    new = plan.landed(t, t + 0.001)
    assert new.touch_down[1] == t + 0.001 and new.touch_down[2:] == plan.touch_down[2:]
    assert new.lift_off == plan.lift_off and new.touch_down[0] == plan.touch_down[0]
    assert new.footholds == plan.footholds
    np.testing.assert_allclose(new.at(t).com, plan.at(t).com, atol=1e-12)  # the CoM goes on from where it was
    assert all(new.at(t + 0.002).contact) and not plan.at(t + 0.002).contact[0]
    np.testing.assert_allclose(new.at(t + 0.002).feet["l"][0], plan.footholds[1][1], atol=1e-12)
    w2 = new.omega**2
    for s in np.linspace(t + 0.005, new.duration - 0.005, 60):
        r = new.at(s)
        np.testing.assert_allclose(r.com_acc, w2 * (r.com - r.vrp), atol=1e-9)
        np.testing.assert_allclose(r.dcm, r.com + r.com_vel / new.omega, atol=1e-12)
    with pytest.raises(BadValueError, match="single support"):
        plan.landed(td + 0.05, td + 0.06)
    with pytest.raises(BadValueError, match="touch_down"):
        plan.landed(t, td + 0.01)  # later than planned: not sooner
    with pytest.raises(BadValueError, match="touch_down"):
        plan.landed(t, t)
