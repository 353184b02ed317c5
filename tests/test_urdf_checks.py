"""The URDF parser's physics checks (inertials per rigid body, mimic and duplicate joints), the
``allow_massless`` opt-out through ``frames.toml``, every URDF in pybullet_data, and our joint order
against Pinocchio's."""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import pybullet_data
import pytest

from models.common.rbd import FloatingBase
from models.common.urdf import Tree, URDFError, bodies, parse
from models.common.urdf_model import BASE_Q, BASE_V, FRAMES_FILE, URDF_FILE, load, read_settings, select_frames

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
    "floating base without an inertial": (
        _with((f'<link name="base"><inertial><mass value="2"/>{UNIT}</inertial></link>', '<link name="base"/>')),
        "link 'base' (the floating base): no <inertial>",
    ),
    "indefinite inertia": (
        _with(_arm(_inertia(1, 1, 1, ixy=2))),
        "link 'arm' inertia: principal moments [-1, 1, 3]: not positive semi-definite",
    ),
    "triangle inequality broken": (
        _with(_arm(_inertia(1, 1, 2.5))),
        "link 'arm' inertia: principal moments [1, 1, 2.5] break the triangle inequality",
    ),
    "invalid inertia on a welded link": (
        _with(
            (
                '<link name="tool"/>',
                f'<link name="tool"><inertial><mass value="0.1"/>{_inertia(1, 2, 4)}</inertial></link>',
            )
        ),
        "link 'tool' inertia: principal moments [1, 2, 4] break the triangle inequality",
    ),
    "rod spun about its own axis": (
        _with(_arm(_inertia(1, 1, 0), origin='xyz="0 0 0"')),
        "joint 'j1': link 'arm' and all it carries have no inertia about the joint axis",
    ),
    "floating rod": (
        '<robot name="rod"><link name="rod"><inertial><mass value="0.1"/>'
        f"{_inertia(1, 1, 0)}</inertial></link></robot>",
        "link 'rod' (the floating base, with all it carries at q = 0): principal moments [0, 1, 1] about the "
        "centre of mass: not positive definite",
    ),
    "mimic joint": (
        _with(("</robot>", SECOND_ARM.format(name="j2", extra='<mimic joint="j1" multiplier="-1" offset="0.5"/>'))),
        "joint 'j2' mimics joint 'j1' (q = -1 * q_j1 + 0.5): mimic joints are not supported",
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
    with pytest.raises(URDFError, match=r"link 'tool' inertia: .* triangle inequality"):
        parse(broken, allow_massless=True)


#: A fixed-base arm in PyBullet's style: the world link has no inertial.
FIXED_BASE = _with((f'<link name="base"><inertial><mass value="2"/>{UNIT}</inertial></link>', '<link name="base"/>'))


def _folder(tmp_path: Path, urdf: str, frames_toml: str | None) -> Path:
    folder = tmp_path / "arm"
    folder.mkdir(parents=True)
    (folder / URDF_FILE).write_text(urdf)
    if frames_toml is not None:
        (folder / FRAMES_FILE).write_text(frames_toml)
    return folder


def test_allow_massless_through_frames_toml(tmp_path):
    with pytest.raises(URDFError, match="link 'base' \\(the floating base\\): no <inertial>"):
        load(_folder(tmp_path / "strict", FIXED_BASE, 'frames = ["tool"]\n'))
    folder = _folder(tmp_path / "lenient", FIXED_BASE, 'frames = ["tool"]\nallow_massless = true\n')
    assert read_settings(folder).allow_massless
    model = load(folder)
    assert model.function("mass_matrix").size1_out(0) == 7
    alone = _folder(tmp_path / "alone", FIXED_BASE, "allow_massless = true\n")
    assert select_frames(read_settings(alone), parse(FIXED_BASE, allow_massless=True)) == [
        "tool"
    ]  # no list: the leaf links


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("allow_massless = 1\n", "'allow_massless' must be true or false, not 1"),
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


# --- every URDF that ships with pybullet_data -----------------------------------------------------------

#: Refused already before the inertial checks (malformed for any parser, or outside our joint model).
REJECTED_BEFORE = {
    "bicycle/bike.urdf": "origin xyz: '0.07, 0, -0.69' is not 3 numbers",  # commas
    "biped/biped2d_pybullet.urdf": "not well-formed XML",  # XML declaration after a comment
    "cube_no_rotation.urdf": "lower 1.0 above upper -1.0",
    "differential/diff_ring.urdf": "not well-formed XML",
    "humanoid/humanoid.urdf": "not well-formed XML",
    "husky/husky.urdf": "$(optenv HUSKY_IMU_XYZ",  # an unexpanded xacro expression
    "quadruped/microtaur/microtaur.urdf": "'-3.14159 1.57079 0 0' is not 3 finite numbers",
    "spherical_joint_limit.urdf": "type 'spherical'",
    "torus_deform.urdf": "found none (a cycle)",  # a deformable body: no link at all
}
MASSLESS_BASE = "(the floating base"  # PyBullet's fixed bases: a root link of mass 0 or without inertial
TRIANGLE = "break the triangle inequality"
#: Refused by the inertial and joint checks: each a singular mass matrix, an inertia no body has, or a mimic.
REJECTED_NOW = {
    # root link of mass 0 (PyBullet's "static" convention): the floating base is massless
    "cartpole.urdf": MASSLESS_BASE,
    "kuka_iiwa/model.urdf": MASSLESS_BASE,
    "kuka_iiwa/model_vr_limits.urdf": MASSLESS_BASE,
    "plane.urdf": MASSLESS_BASE,
    "plane100.urdf": MASSLESS_BASE,
    "plane_implicit.urdf": MASSLESS_BASE,
    "plane_transparent.urdf": MASSLESS_BASE,
    "samurai.urdf": MASSLESS_BASE,
    "sphere2red_nocol.urdf": MASSLESS_BASE,
    "table/table.urdf": MASSLESS_BASE,
    "table_square/table_square.urdf": MASSLESS_BASE,  # its 'world' root, baseLink fixed to it, both mass 0
    "toys/concave_box.urdf": MASSLESS_BASE,
    "tray/tray.urdf": MASSLESS_BASE,
    "tray/tray_textured2.urdf": MASSLESS_BASE,
    "tray/traybox.urdf": MASSLESS_BASE,
    # root link 'world' without an inertial
    "cube_rotate.urdf": MASSLESS_BASE,
    "pendulum5.urdf": MASSLESS_BASE,
    # a link whose largest principal moment exceeds the sum of the other two (by 0.7 % to 16 %)
    "TwoJointRobot_w_fixedJoints.urdf": TRIANGLE,
    "TwoJointRobot_wo_fixedJoints.urdf": TRIANGLE,
    "mini_cheetah/mini_cheetah.urdf": TRIANGLE,
    "xarm/link2.urdf": TRIANGLE,
    "xarm/link2_com.urdf": TRIANGLE,
    "xarm/link3.urdf": TRIANGLE,
    "xarm/link3_com.urdf": TRIANGLE,
    "xarm/xarm6_robot.urdf": TRIANGLE,
    "xarm/xarm6_robot_white.urdf": TRIANGLE,
    # mimic joints (the gripper fingers); xarm6_with_gripper also breaks the triangle inequality
    "franka_panda/panda.urdf": "mimics joint 'panda_finger_joint1'",
    "xarm/xarm6_with_gripper.urdf": "mimics joint 'drive_joint'",
    # 1000 single free bodies with a rod's inertia (1, 1, 0) and mass 0.1: the floating base cannot spin
    # about the rod's axis (a zero row in the mass matrix)
    **{
        f"random_urdfs/{k:03d}/{k:03d}.urdf": "principal moments [0, 1, 1] about the centre of mass"
        for k in range(1000)
    },
}


def test_every_pybullet_urdf_is_accepted_unless_listed():
    refused: dict[str, str] = {}
    accepted = []
    for path in sorted(DATA.rglob("*.urdf")):
        rel = path.relative_to(DATA).as_posix()
        try:
            parse(path)
            accepted.append(rel)
        except URDFError as exc:
            refused[rel] = str(exc)
    expected = {**REJECTED_BEFORE, **REJECTED_NOW}
    assert set(refused) == set(expected), (sorted(set(refused) - set(expected)), sorted(set(expected) - set(refused)))
    wrong = {k: msg for k, msg in refused.items() if expected[k] not in msg}
    assert not wrong, wrong
    assert len(accepted) == 58 and {"a1/a1.urdf", "laikago/laikago.urdf", "r2d2.urdf"} <= set(accepted)


def test_pybullet_fixed_bases_parse_with_allow_massless():
    for rel, reason in REJECTED_NOW.items():
        if reason == MASSLESS_BASE:
            parse(DATA / rel, allow_massless=True)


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
    fb = FloatingBase(tree)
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
