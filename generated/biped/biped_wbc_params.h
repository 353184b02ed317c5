/* biped_wbc_params.h: written by roughgen from models/biped/params.toml and model.urdf. */
#ifndef BIPED_WBC_PARAMS_H
#define BIPED_WBC_PARAMS_H

#include "biped_real.h"

#define BIPED_WBC_DECAY BIPED_LIT(0.9)
#define BIPED_WBC_DAMPING BIPED_LIT(2.0)
static const biped_real biped_wbc_tau_max[12] = {BIPED_LIT(100.0), BIPED_LIT(150.0), BIPED_LIT(150.0), BIPED_LIT(200.0), BIPED_LIT(100.0), BIPED_LIT(60.0), BIPED_LIT(100.0), BIPED_LIT(150.0), BIPED_LIT(150.0), BIPED_LIT(200.0), BIPED_LIT(100.0), BIPED_LIT(60.0)};

#endif
