/* biped_wbc_ports.h: written by roughgen from models/biped/tick.py and model.urdf; do not edit.
 * The out structs of the control ticks declared in biped_wbc.h. */
#ifndef BIPED_WBC_PORTS_H
#define BIPED_WBC_PORTS_H

#include "biped_real.h"

#define BIPED_WBC_NQ 19      /* configuration: base position (3), quaternion (4), joints (12) */
#define BIPED_WBC_NV 18      /* velocities: base twist (6), joint rates (12) */
#define BIPED_WBC_NJ 12      /* actuated joints */
#define BIPED_WBC_NX 50      /* QP variables: dv (18) and rho (32) */
#define BIPED_WBC_NSTATE 8   /* com (3), com_vel (3), dcm (2) */
#define BIPED_WBC_FALLBACK 5 /* the QP failed: fallback torques written */

/* biped_wbc_step's output */
typedef struct {
  biped_real tau[BIPED_WBC_NJ];       /* joint torques to apply */
  biped_real x[BIPED_WBC_NX];         /* the solution (zeros after a fallback) */
  biped_real state[BIPED_WBC_NSTATE]; /* the CoM, its velocity and the DCM (x, y) as the controller saw them */
  int qp_status;                      /* rg_qp status (0 ok) */
  int qp_iterations;                  /* rg_qp iterations of this solve (0 if none ran) */
} biped_wbc_out;

/* biped_ik_step's output */
typedef struct {
  biped_real q_d[BIPED_WBC_NQ]; /* the planned configuration after this tick */
  biped_real v_d[BIPED_WBC_NV]; /* the planned velocities of this tick */
  int qp_status;                /* rg_qp status (0 ok) */
  int qp_iterations;            /* rg_qp iterations of this solve (0 if none ran) */
} biped_ik_out;

#endif /* BIPED_WBC_PORTS_H */
