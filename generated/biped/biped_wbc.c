/* biped_wbc.c: see biped_wbc.h. */
#include "biped_wbc.h"

#include "biped_wbc_params.h"
#include "rg_qp.h"

static rg_qp_work work, ik_work;
static biped_wbc_qp_out qp;
static biped_ik_qp_out ik;

void biped_wbc_reset(void) {
  rg_qp_reset(&work);
  rg_qp_reset(&ik_work);
}

int biped_wbc_qp_part_cycles(int part) { return rg_qp_part_cycles(&work, part); }

static biped_real clamp(biped_real x, biped_real lim) { return x > lim ? lim : (x < -lim ? -lim : x); }

int biped_wbc_step(const biped_wbc_qp_in *in, biped_wbc_out *out) {
  int i, k, status = biped_wbc_qp(in, &qp);
  out->qp_iterations = 0;
  for (k = 0; k < BIPED_WBC_NSTATE; ++k) out->state[k] = qp.state[k];
  if (status == BIPED_OK) {
    out->qp_status = rg_qp_solve(&work, BIPED_WBC_NX, BIPED_WBC_NM, &qp.H[0][0], qp.g, &qp.A[0][0], qp.lo, qp.hi, 1,
                                 0, out->x);
    out->qp_iterations = rg_qp_iterations(&work);
    if (out->qp_status == RG_QP_OK) {
      for (i = 0; i < BIPED_WBC_NJ; ++i) {
        biped_real t = qp.t0[i];
        for (k = 0; k < BIPED_WBC_NX; ++k) t += qp.T[i][k] * out->x[k];
        out->tau[i] = clamp(t, biped_wbc_tau_max[i]);
      }
      return BIPED_OK;
    }
    rg_qp_reset(&work);
  } else {
    out->qp_status = RG_QP_NOT_FINITE;
  }
  for (k = 0; k < BIPED_WBC_NX; ++k) out->x[k] = 0;
  for (i = 0; i < BIPED_WBC_NJ; ++i) {
    biped_real t = in->tau_prev[i], w = in->v[6 + i];
    t = (t == t && t - t == 0) ? BIPED_WBC_DECAY * t : 0;
    if (w == w && w - w == 0) t -= BIPED_WBC_DAMPING * w;
    out->tau[i] = clamp(t, biped_wbc_tau_max[i]);
  }
  return BIPED_WBC_FALLBACK;
}

int biped_ik_step(const biped_ik_qp_in *in, biped_ik_out *out) {
  biped_integrate_in step_in;
  biped_integrate_out step_out;
  int k, status = biped_ik_qp(in, &ik);
  out->qp_iterations = 0;
  out->qp_status = RG_QP_NOT_FINITE;
  if (status == BIPED_OK) {
    out->qp_status = rg_qp_solve(&ik_work, BIPED_WBC_NV, BIPED_WBC_NJ, &ik.H[0][0], ik.g, &ik.A[0][0], ik.lo, ik.hi, 1,
                                 0, out->v_d);
    out->qp_iterations = rg_qp_iterations(&ik_work);
  }
  if (out->qp_status != RG_QP_OK) {
    rg_qp_reset(&ik_work);
    for (k = 0; k < BIPED_WBC_NV; ++k) out->v_d[k] = 0;
  }
  for (k = 0; k < BIPED_WBC_NQ; ++k) step_in.q[k] = in->q_d[k];
  for (k = 0; k < BIPED_WBC_NV; ++k) step_in.v[k] = out->v_d[k];
  if (biped_integrate(&step_in, &step_out) != BIPED_OK || out->qp_status != RG_QP_OK) {
    for (k = 0; k < BIPED_WBC_NQ; ++k) out->q_d[k] = in->q_d[k];
    return BIPED_WBC_FALLBACK;
  }
  for (k = 0; k < BIPED_WBC_NQ; ++k) out->q_d[k] = step_out.q_next[k];
  return BIPED_OK;
}
