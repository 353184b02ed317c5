"""The URDF parser's physics checks (inertia per rigid body, a regular mass matrix, mimic and duplicate
joints), the base it chooses, the ``base``, ``mend_inertia`` and ``allow_massless`` settings through
``frames.toml``, and our joint order against Pinocchio's. Every URDF of example-robot-data and
pybullet_data: ``tests/test_urdf_public.py``."""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import pybullet_data
import pytest

from models.common.inertia import BODY_TOL
from models.common.rbd import TreeDynamics
from models.common.urdf import URDFError, parse
from models.common.urdf_model import BASE_Q, BASE_V, FRAMES_FILE, URDF_FILE, load, read_settings, select_frames
from models.common.urdf_tree import Tree, bodies

DATA = Path(pybullet_data.getDataPath())
BIPED = Path(__file__).resolve().parent.parent / "models" / "biped" / "model.urdf"

UNIT = '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
ARM_INERTIAL = '<inertial><origin xyz="0.5 0 0"/><mass value="1"/>' + UNIT + "</inertial>"
#: A base, an arm on a revolute joint and a tool fixed to the arm, without an inertial of its own.
ROBOT = f"""<robot name="r">
  <link name="base"><inertial><mass value="2"/>{UNIT}</inertial></link>
  <link name="arm">{ARM_INERTIAL}</link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint>
  <joint name="weld" type="fixed"><parent link="arm"/><child link="tool"/><origin xyz="1 0 0"/></joint>
</robot>"""
SECOND_ARM = (
    '<link name="arm2"><inertial><mass value="1"/>' + UNIT + "</inertial></link>"
    '<joint name="{name}" type="revolute"><parent link="arm"/><child link="arm2"/>{extra}</joint></robot>'
)


#: A fixed-base arm in PyBullet's style: the world link has no inertial.
FIXED_BASE = ROBOT.replace(
    f'<link name="base"><inertial><mass value="2"/>{UNIT}</inertial></link>', '<link name="base"/>'
)


def _with(*edits: tuple[str, str]) -> str:
    """``ROBOT`` with each ``(old, new)`` replaced once (the old text must be there)."""
    text = ROBOT
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def _inertia(ixx: float, iyy: float, izz: float, ixy: float = 0.0) -> str:
    return f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>'


def _arm(inertia: str, mass: float = 1.0, origin: str = 'xyz="0.5 0 0"') -> tuple[str, str]:
    """The edit of ``ROBOT`` that gives the arm this inertial (by default its CoM 0.5 m off the joint axis)."""
    return ARM_INERTIAL, f'<inertial><origin {origin}/><mass value="{mass}"/>{inertia}</inertial>'


BAD = {
    "moving link without an inertial": (
        _with((ARM_INERTIAL, "")),
        "link 'arm' (moved by joint 'j1'; fixed to it: tool): no <inertial>",
    ),
    "moving link of mass zero": (
        _with(_arm(UNIT, mass=0)),
        "link 'arm' (moved by joint 'j1'; fixed to it: tool): mass 0",
    ),
    "indefinite inertia": (
        _with(_arm(_inertia(1, 1, 1, ixy=2))),
        "link 'arm' (moved by joint 'j1'; fixed to it: tool): principal moments [-1, 1, 3] kg m^2 about its "
        "centre of mass not positive semi-definite (one is negative: -1); tolerance 3.5e-06 kg m^2 (1e-06 of "
        "the trace of its inertia about its joint); --mend-inertia",
    ),
    "triangle inequality broken": (
        _with(_arm(_inertia(1, 1, 2.5))),
        "link 'arm' (moved by joint 'j1'; fixed to it: tool): principal moments [1, 1, 2.5] kg m^2 about its "
        "centre of mass break the triangle inequality by 25 %",
    ),
    "rod spun about its own axis": (
        _with(_arm(_inertia(1, 1, 0), origin='xyz="0 0 0"')),
        "joint 'j1': link 'arm' and all it carries have no inertia about the joint axis",
    ),
    "floating rod": (
        '<robot name="rod"><link name="rod"><inertial><mass value="0.1"/>'
        f"{_inertia(1, 1, 0)}</inertial></link></robot>",
        "link 'rod' (the floating base, with all it carries): principal moments [0, 1, 1] about the "
        "centre of mass: not positive definite",
    ),
    "mimic joint with multiplier 0": (
        _with(("</robot>", SECOND_ARM.format(name="j2", extra='<mimic joint="j1" multiplier="0"/>'))),
        "joint 'j2' mimic multiplier: 0",
    ),
    "mimic joints in a cycle": (
        _with(
            (
                "</robot>",
                SECOND_ARM.format(name="j2", extra='<mimic joint="j3"/>').replace("</robot>", "")
                + '<link name="arm3"><inertial><mass value="1"/>'
                + UNIT
                + '</inertial></link><joint name="j3" type="revolute"><parent link="arm2"/><child link="arm3"/>'
                '<mimic joint="j2"/></joint></robot>',
            )
        ),
        "mimic",
    ),
    "two joints with one name": (
        _with(("</robot>", SECOND_ARM.format(name="j1", extra=""))),
        "joint 'j1' is defined twice",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_each_bad_urdf_gets_one_line_naming_the_element(case):
    text, message = BAD[case]
    with pytest.raises(URDFError) as info:
        parse(text)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_a_massless_link_welded_to_a_massive_one_is_accepted():
    tree = parse(ROBOT)
    assert bodies(tree) == {"base": ["base"], "arm": ["arm", "tool"]}
    zero = '<inertial><mass value="0"/>' + _inertia(0, 0, 0) + "</inertial>"
    parse(_with(('<link name="tool"/>', f'<link name="tool">{zero}</link>')))


#: A sensor of 0.1 kg welded to the arm whose own inertia breaks the triangle inequality (by 33 %).
BAD_SENSOR = _with(
    ('<link name="tool"/>', f'<link name="tool"><inertial><mass value="0.1"/>{_inertia(1, 2, 4)}</inertial></link>')
)


def test_an_unphysical_link_in_a_physical_body_is_a_note():
    tree = parse(BAD_SENSOR)
    assert tree.notes == (
        "link 'tool' inertia: principal moments [1, 2, 4] break the triangle inequality by 33.3 % (each must be "
        "at most the sum of the other two); harmless: the body of link 'arm', which is physical",
    )
    assert np.array_equal(tree.inertials["tool"].inertia, np.diag([1.0, 2.0, 4.0])) and not tree.mends  # as written


def test_rounding_noise_in_the_moments_passes_and_a_real_fault_does_not():
    """Moments a CAD export writes as -2e-22 are zeros; the body tolerance is 1e-6 of its trace about the joint."""
    parse(_with(_arm(_inertia(-2.46e-22, 1.5e-06, 1.5e-06), mass=1e-3)))  # a thin rod
    trace = 1e-3 * 0.25 * 2 + 3e-06  # the mass 0.5 m off the joint, and its own moments
    with pytest.raises(URDFError, match="one is negative"):
        parse(_with(_arm(_inertia(-2 * BODY_TOL * trace, 1.5e-06, 1.5e-06), mass=1e-3)))


def test_mend_inertia_moves_a_body_to_the_nearest_physical_inertia_and_says_so():
    broken = _with(_arm(_inertia(1, 1, 2.5)))
    tree = parse(broken, mend_inertia=True)
    assert [m.line() for m in tree.mends] == [
        "link 'arm': principal moments [1, 1, 2.5] -> [1.16667, 1.16667, 2.33333] kg m^2"
    ]
    lam = np.linalg.eigvalsh(tree.inertials["arm"].inertia)
    assert np.allclose(lam, [7 / 6, 7 / 6, 7 / 3]) and lam[2] <= lam[0] + lam[1] + 1e-12
    parse(
        broken.replace("2.5", str(lam[2])).replace('ixx="1"', f'ixx="{lam[0]}"').replace('iyy="1"', f'iyy="{lam[1]}"')
    )
    negative = parse(_with(_arm(_inertia(1, 1, 1, ixy=2))), mend_inertia=True)
    assert negative.mends[0].after.min() >= 0 and negative.mends[0].link == "arm"


def test_the_root_chooses_the_base_and_the_flag_overrides_it():
    assert (parse(ROBOT).base, parse(ROBOT).base_why) == ("floating", "the root link 'base' has mass")
    fixed = parse(FIXED_BASE)
    assert (fixed.base, fixed.base_why) == ("fixed", "the root link 'base' and the links fixed to it have no mass")
    world = parse(ROBOT.replace('"base"', '"world"'))
    assert (world.base, world.base_why) == ("fixed", "the root link is 'world'")
    assert parse(ROBOT, base="fixed").base == "fixed"
    with pytest.raises(URDFError, match="the mass matrix is singular"):
        parse(FIXED_BASE, base="floating")  # a massless floating base adds motions that move nothing
    with pytest.raises(URDFError, match="base 'welded' is not one of fixed, floating"):
        parse(ROBOT, base="welded")


def test_a_mimic_joint_follows_its_joint_and_has_no_coordinate():
    mimic = _with(("</robot>", SECOND_ARM.format(name="j2", extra='<mimic joint="j1" multiplier="-1" offset="0.5"/>')))
    tree = parse(mimic)
    j2 = next(j for j in tree.moving if j.name == "j2")
    assert j2.mimic is not None and (j2.mimic.joint, j2.mimic.multiplier, j2.mimic.offset) == ("j1", -1.0, 0.5)
    assert [j.name for j in tree.independent] == ["j1"]
    dyn = TreeDynamics(tree)
    assert (dyn.nq, dyn.nv) == (8, 7)


@pytest.mark.parametrize(
    ("edit", "what"),
    [
        (_arm(_inertia(1, 2, 3)), "thin plate"),
        (_arm(_inertia(0.1, 0.2, 0.3), origin='rpy="0.3 -1.1 2.0" xyz="0.5 0 0"'), "rotated thin plate"),
        (_arm(_inertia(0, 0, 0)), "point mass off the axis"),
        (_arm(_inertia(1, 0, 1), origin='xyz="0 0 0"'), "rod across the axis"),
    ],
)
def test_degenerate_but_physical_inertias_pass(edit, what):
    """Equality in the triangle inequality (rounded), and zero moments where the joint still moves inertia."""
    parse(_with(edit))


def test_allow_massless_skips_only_the_mass_checks():
    massless = _with((ARM_INERTIAL, ""))
    assert parse(massless, allow_massless=True).inertials["arm"].mass == 0
    broken = _with(
        (ARM_INERTIAL, ""),
        ('<link name="tool"/>', f'<link name="tool"><inertial><mass value="1"/>{_inertia(1, 1, 3)}</inertial></link>'),
    )
    with pytest.raises(
        URDFError, match=r"link 'arm' \(moved by joint 'j1'; fixed to it: tool\): .* triangle inequality"
    ):
        parse(broken, allow_massless=True)


def _folder(tmp_path: Path, urdf: str, frames_toml: str | None) -> Path:
    folder = tmp_path / "arm"
    folder.mkdir(parents=True)
    (folder / URDF_FILE).write_text(urdf)
    if frames_toml is not None:
        (folder / FRAMES_FILE).write_text(frames_toml)
    return folder


def test_base_mend_and_allow_massless_through_frames_toml(tmp_path):
    fixed = load(_folder(tmp_path / "fixed", FIXED_BASE, 'frames = ["tool"]\n'))
    assert fixed.function("mass_matrix").size1_out(0) == 1 and fixed.coordinates == {"q": ["j1"], "v": ["j1"]}
    assert fixed.doc.startswith("fixed-base dynamics")
    floating = 'frames = ["tool"]\nbase = "floating"\n'
    with pytest.raises(URDFError, match="the mass matrix is singular"):
        load(_folder(tmp_path / "strict", FIXED_BASE, floating))
    folder = _folder(tmp_path / "lenient", FIXED_BASE, floating + "allow_massless = true\n")
    assert read_settings(folder).allow_massless and read_settings(folder).base == "floating"
    model = load(folder)
    assert model.function("mass_matrix").size1_out(0) == 7
    alone = _folder(tmp_path / "alone", FIXED_BASE, "allow_massless = true\n")
    assert select_frames(read_settings(alone), parse(FIXED_BASE, allow_massless=True)) == [
        "tool"
    ]  # no list: the leaf links
    broken = _with(_arm(_inertia(1, 1, 2.5)))
    with pytest.raises(URDFError, match="--mend-inertia"):
        load(_folder(tmp_path / "broken", broken, None))
    assert load(_folder(tmp_path / "mended", broken, "mend_inertia = true\n")).function("mass_matrix").size1_out(0) == 7


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("allow_massless = 1\n", "'allow_massless' must be true or false, not 1"),
        ('mend_inertia = "yes"\n', "'mend_inertia' must be true or false, not 'yes'"),
        ('base = "welded"\n', "'base' must be 'fixed' or 'floating', not 'welded'"),
        ("allow_masless = true\n", "unknown key 'allow_masless'"),
        ("frames = []\n", "'frames' must be a non-empty list"),
    ],
)
def test_bad_frames_toml_names_the_key(tmp_path, toml, message):
    with pytest.raises(URDFError, match=re.escape(f"{FRAMES_FILE}: {message}")):
        load(_folder(tmp_path, ROBOT, toml))


def test_coordinates_name_every_entry_of_q_and_v(tmp_path):
    model = load(_folder(tmp_path, ROBOT, None))
    assert model.coordinates == {"q": [*BASE_Q, "j1"], "v": [*BASE_V, "j1"]}
    m = model.function("mass_matrix")
    assert m.size1_in(0) == len(model.coordinates["q"]) and m.size1_out(0) == len(model.coordinates["v"])


def test_the_shipped_biped_is_accepted():
    assert len(parse(BIPED).moving) == 12


# --- our joint order against Pinocchio's ----------------------------------------------------------------

PIN_ROBOTS = {
    "a1": DATA / "a1" / "a1.urdf",
    "minitaur": DATA / "quadruped" / "minitaur.urdf",
    "r2d2": DATA / "r2d2.urdf",
}


def _sorted_by_joint_name(tree: Tree) -> list[str]:
    """Moving joints depth first from the root, each link's children sorted by joint name."""
    out: list[str] = []

    def visit(link: str) -> None:
        for j in sorted(tree.children[link], key=lambda j: j.name):
            if j.moves:
                out.append(j.name)
            visit(j.child)

    visit(tree.root)
    return out


def _pin_state(model, ours: tuple[str, ...], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's q for our q, and for each entry of its v the index of ours (continuous: cos, sin in q)."""
    q_pin = np.zeros(model.nq)
    q_pin[:7] = q[:7]
    v_ours = np.zeros(model.nv, dtype=int)
    v_ours[:6] = np.arange(6)
    for i in range(2, model.njoints):
        joint, k = model.joints[i], ours.index(model.names[i])
        angle = q[7 + k]
        q_pin[joint.idx_q : joint.idx_q + joint.nq] = [np.cos(angle), np.sin(angle)] if joint.nq == 2 else [angle]
        assert joint.nv == 1
        v_ours[joint.idx_v] = 6 + k
    return q_pin, v_ours


@pytest.mark.parametrize("robot", sorted(PIN_ROBOTS))
def test_joint_order_maps_to_pinocchio(robot):
    pin = pytest.importorskip("pinocchio")
    path = PIN_ROBOTS[robot]
    tree = parse(path)  # all three pass the checks as they are
    fb = TreeDynamics(tree)
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    data = model.createData()
    theirs = list(model.names[2:])
    assert set(fb.joint_names) == set(theirs) and len(theirs) == fb.nj
    perm = [fb.joint_names.index(n) for n in theirs]  # Pinocchio's joint k is our joint perm[k]
    assert sorted(perm) == list(range(fb.nj))
    assert list(fb.joint_names) != theirs  # ours: children in file order; Pinocchio: sorted by joint name
    assert _sorted_by_joint_name(tree) == theirs
    q = ca.SX.sym("q", fb.nq)
    mass = ca.Function("M", [q], [fb.mass_matrix(q)])
    rng = np.random.default_rng(7)
    for _ in range(3):
        quat = rng.normal(size=4)
        qq = np.concatenate([rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-np.pi, np.pi, fb.nj)])
        q_pin, v_ours = _pin_state(model, fb.joint_names, qq)
        m_ref = pin.crba(model, data, q_pin)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        m_ours = np.array(mass(qq))[np.ix_(v_ours, v_ours)]
        assert np.max(np.abs(m_ours - m_ref)) <= 1e-9 * np.max(np.abs(m_ref))
