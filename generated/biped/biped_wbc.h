/* biped_wbc.h: the biped's control ticks: the whole-body QP (generated data
 * biped_wbc_qp, the embedded solver rg_qp, joint torques) and the IK QP
 * (biped_ik_qp, rg_qp, biped_integrate).
 *
 * On a failed solve (or non-finite data) the tick returns BIPED_WBC_FALLBACK
 * and writes the documented safe torques: the previous torques times the
 * decay of params.toml minus a joint damping term, within the torque limits.
 * C99, no allocation, no I/O; the solver's warm start lives in static storage,
 * so one controller per program. The out structs (biped_wbc_out, biped_ik_out),
 * BIPED_WBC_FALLBACK and the sizes are in the generated biped_wbc_ports.h. */
#ifndef BIPED_WBC_H
#define BIPED_WBC_H

#include "biped.h"
#include "biped_wbc_ports.h" /* the out structs and sizes, generated from models/biped/tick.py */
#include "rg_qp.h"           /* the solver's parts, RG_QP_PART_... */

/* One tick. in->tau_prev must hold the torques applied at the previous tick. */
int biped_wbc_step(const biped_wbc_qp_in *in, biped_wbc_out *out);
/* Forget the solvers' warm starts (at a new run). */
void biped_wbc_reset(void);
/* The last whole-body solve's cycles in one of its parts (RG_QP_PART_...), by the build's RG_QP_CLOCK
 * (0 in a build without one; see rg_qp.h). */
int biped_wbc_qp_part_cycles(int part);

/* One IK tick from the planned configuration in->q_d: the IK QP's velocities (within the joint
 * limits over the tick) and the configuration they lead to. On a failed solve: BIPED_WBC_FALLBACK,
 * zero velocities and the configuration held. */
int biped_ik_step(const biped_ik_qp_in *in, biped_ik_out *out);

#endif /* BIPED_WBC_H */
