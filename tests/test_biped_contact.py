"""The biped's contact model in its whole-body QP: the faces of the sole's wrench cone against the
corner forces that make it (a non-negative least-squares fit of the edges, scipy), the wrench's
generalised force against the corners' Jacobians at tilted feet, and its regularisation against
the least edge coefficients."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import lstsq
from scipy.optimize import nnls

from models.biped import HERE, load_params, standing_q
from models.biped.wbc import EDGES, FEET, WBC, WRENCH_UNIT, cone_edges, sole_frames
from models.common.urdf import parse


@pytest.fixture(scope="module")
def wbc() -> WBC:
    return WBC(parse(HERE / "model.urdf"), load_params())


def test_faces_hold_what_the_corners_make_and_refuse_the_rest(wbc):
    rng = np.random.default_rng(3)
    for gens, faces in zip(wbc.generators, wbc.faces, strict=True):
        assert faces.shape == (16, 6)
        assert np.max(faces @ gens) < 1e-9  # every edge force is inside
        inside = refused = 0
        for _ in range(3000):
            w = rng.normal(size=6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
            w[2] = abs(w[2]) * rng.uniform(0.5, 3)
            _, res = nnls(gens, w)
            made = res < 1e-9 * np.linalg.norm(w)
            held = bool(np.all(faces @ w <= 1e-9 * np.linalg.norm(w)))
            assert held == made, f"faces say {held}, the corners' edges {made} for {w}"
            inside += made
            refused += not made
        assert inside > 100 and refused > 100  # both sides of the cone were tried


def test_wrench_maps_to_the_corners_generalised_force(wbc):
    """At tilted, turned feet: J_centre^T R f + J_w^T R tau equals the corner forces R u_e rho mapped
    through each corner's own Jacobian."""
    fb, nv = wbc.fb, wbc.nv
    q, v = ca.SX.sym("q", fb.nq), ca.SX.sym("v", nv)
    feet = [f"{f}_foot" for f in FEET]
    corners = [c for f in FEET for c in sole_frames(f)]
    frames, _ = fb.motions(q, v, [*feet, *corners])

    def jac(twist):
        return ca.substitute(ca.jacobian(twist, v), v, ca.DM.zeros(nv))

    u = ca.DM(cone_edges(wbc.p.mu))
    per_edge = ca.horzcat(*(ca.mtimes(jac(frames[c][2])[0:3, :].T, ca.mtimes(frames[c][1], u)) for c in corners))
    qp = wbc.function()
    dyn = ca.Function("dyn", [q], [per_edge])
    rng = np.random.default_rng(5)
    for _ in range(5):
        q0 = standing_q()
        q0[7:] += rng.normal(scale=0.2, size=nv - 6)
        q0[3:7] += rng.normal(scale=0.1, size=4)
        q0[3:7] /= np.linalg.norm(q0[3:7])
        rho = rng.uniform(0, 1, len(corners) * EDGES)
        unit = WRENCH_UNIT
        edge_force = np.array(dyn(q0)) @ rho
        x = np.zeros(wbc.n)
        for k in range(len(FEET)):
            w = wbc.generators[k] @ rho[k * 16 : (k + 1) * 16]
            x[nv + 6 * k : nv + 6 * k + 6] = w / unit
        ref = np.zeros(qp.size1_in(2))
        out = qp(q0, np.zeros(nv), ref, np.zeros(wbc.nj))
        a_dyn = np.array(out[2])[0:6, :]  # base rows of [M, -C]: -C x is minus the contact's generalised force
        t_mat = np.array(out[5])
        contact = -np.concatenate([a_dyn[:, nv:] @ x[nv:], t_mat[:, nv:] @ x[nv:]])
        np.testing.assert_allclose(contact, edge_force, rtol=1e-9, atol=1e-9 * np.max(np.abs(edge_force)))
        # the QP's face rows, on the scaled variables, are the faces on the wrench in N and N m
        a_faces = np.array(out[2])[wbc.rows["faces"], :]
        faces = np.concatenate([f @ (x[nv + 6 * k : nv + 6 * k + 6] * unit) for k, f in enumerate(wbc.faces)])
        np.testing.assert_allclose(a_faces @ x, faces, atol=1e-12)
        assert np.max(faces) <= 1e-9  # made by non-negative edge forces: inside


def test_regularisation_is_that_of_the_least_edge_coefficients(wbc):
    """The model's |least x_w|^2 = |rho_min|^2, rho_min the least-norm edge forces (N) making the wrench
    (scipy's lstsq on the generators): FORCE_UNIT^2 times the squared coefficients in units of
    FORCE_UNIT, as the QP once had them."""
    rng = np.random.default_rng(7)
    for gens, least in zip(wbc.generators, wbc.least, strict=True):
        for _ in range(20):
            x_w = rng.normal(size=6)
            rho_min = lstsq(gens, WRENCH_UNIT * x_w)[0]
            assert np.linalg.norm(least @ x_w) ** 2 == pytest.approx(np.linalg.norm(rho_min) ** 2, rel=1e-9)
