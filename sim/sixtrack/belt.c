/* belt.c: the six-track simulation's belt friction per contact (sim/sixtrack/robot.py explains the model).
 *
 * The numpy version in robot.py (belt_forces) is the specification; this is the same arithmetic in
 * the same order, so the same bits. numpy's einsum sums the three products of a row dot product
 * as (p0 + p2) + p1 when both rows are contiguous in memory and left to right from zero when one
 * is a strided view (a column of the link rotations); norms add the squares left to right (numpy's
 * add.reduce); per-track sums add the contacts in order (numpy's bincount). Compiled with -std=c99,
 * which keeps GCC from contracting a*b+c into a fused multiply-add.
 *
 * rows: one contact per row of 20 numbers (ROW in robot.py): track (0..5), normal force, point,
 * contact normal (ground to track, any length), the track link's rotation (row-major) and origin.
 * state: the body's position, velocity and angular velocity (world), the belt speeds {right, left},
 * the flipper rate commands per track, then {weight, mu_long, mu_lat, (slip_reg/mu_long)^2}.
 * out: the force per contact (3n), then per track its normal load (6), its load-weighted slip
 * {along, across} (12) and its load-weighted scrub along the belt, the slip's part from the flipper's
 * own rotation (6). Returns 0, or -1 (out untouched) if a track index is outside 0..5.
 */
#include <math.h>

#define N_TRACKS 6
#define ROW 20

/* einsum's order with a strided operand */
static double dot3_seq(const double *u, const double *v) { return ((0.0 + u[0] * v[0]) + u[1] * v[1]) + u[2] * v[2]; }

/* einsum's order with both operands contiguous */
static double dot3_pair(const double *u, const double *v) { return (u[0] * v[0] + u[2] * v[2]) + u[1] * v[1]; }

static double norm3(const double *u) { return sqrt((u[0] * u[0] + u[1] * u[1]) + u[2] * u[2]); }

static void cross3(const double *u, const double *v, double *out) {
    out[0] = u[1] * v[2] - u[2] * v[1];
    out[1] = u[2] * v[0] - u[0] * v[2];
    out[2] = u[0] * v[1] - u[1] * v[0];
}

static double at_least(double x, double lo) { return x > lo ? x : lo; }

/* out = (u - d v) / max(|u - d v|, 1e-9): u without its part along v (d = u.v), as a unit vector */
static void unit_rejection(const double *u, double d, const double *v, double *out) {
    double len;
    int i;
    for (i = 0; i < 3; ++i) {
        out[i] = u[i] - d * v[i];
    }
    len = at_least(norm3(out), 1e-9);
    for (i = 0; i < 3; ++i) {
        out[i] /= len;
    }
}

int sixtrack_belt_forces(int n, const double *rows, const double *state, double *out) {
    const double *base_pos = state, *base_v = state + 3, *base_w = state + 6, *belt = state + 9;
    const double *flip_rate = state + 11;
    const double weight = state[17], mu_long = state[18], mu_lat = state[19], reg2 = state[20];
    double *force = out, *load = out + 3 * n, *slip = out + 3 * n + N_TRACKS, *scrub = out + 3 * n + 3 * N_TRACKS;
    double per_track[N_TRACKS] = {0.0};
    double acc_long[N_TRACKS] = {0.0}, acc_lat[N_TRACKS] = {0.0}, acc_scrub[N_TRACKS] = {0.0};
    int k, i;
    for (k = 0; k < n; ++k) {
        const double t = rows[ROW * k];
        if (!(t >= 0.0 && t < N_TRACKS)) {
            return -1;
        }
        per_track[(int)t] += rows[ROW * k + 1];
    }
    for (i = 0; i < N_TRACKS; ++i) {
        load[i] = 0.0;
    }
    for (k = 0; k < n; ++k) {
        const double *row = rows + ROW * k, *p = row + 2, *nrm = row + 5, *r = row + 8, *org = row + 17;
        const int t = (int)row[0];
        const double x_t[3] = {r[0], r[3], r[6]}, y_t[3] = {r[1], r[4], r[7]};
        const double nn = norm3(nrm);
        const double nv[3] = {nrm[0] / nn, nrm[1] / nn, nrm[2] / nn};
        const double neg[3] = {-nv[0], -nv[1], -nv[2]};
        double cap = weight / at_least(per_track[t], 1e-9), f_n, m[3], d, belt_dir[3], rel[3], w_x_r[3];
        double v_pt[3], arm[3], y_x_arm[3], v_flip[3], s[3], e_long[3], e_lat[3], s_long, s_lat, u_long, u_lat, gain;
        const double v_belt = (t % 2 == 0) ? belt[1] : belt[0];
        cap = cap < 1.0 ? cap : 1.0;
        f_n = row[1] * cap;
        /* outward normal of the belt contour at the contact, and the belt surface's direction */
        unit_rejection(neg, dot3_seq(neg, y_t), y_t, m); /* y_t: a column of the rotation */
        cross3(y_t, m, belt_dir);
        /* the contact point's velocity from the body's motion and the commanded flipper rate */
        for (i = 0; i < 3; ++i) {
            rel[i] = p[i] - base_pos[i];
            arm[i] = p[i] - org[i];
        }
        cross3(base_w, rel, w_x_r);
        cross3(y_t, arm, y_x_arm);
        for (i = 0; i < 3; ++i) {
            v_flip[i] = flip_rate[t] * y_x_arm[i];
            v_pt[i] = base_v[i] + w_x_r[i];
            v_pt[i] += v_flip[i];
            s[i] = v_pt[i] + v_belt * belt_dir[i];
        }
        d = dot3_pair(s, nv);
        for (i = 0; i < 3; ++i) {
            s[i] -= d * nv[i];
        }
        unit_rejection(x_t, dot3_seq(x_t, nv), nv, e_long);
        cross3(nv, e_long, e_lat);
        s_long = dot3_pair(s, e_long);
        s_lat = dot3_pair(s, e_lat);
        /* elliptic cone, saturating smoothly with the slip */
        u_long = s_long / mu_long;
        u_lat = s_lat / mu_lat;
        gain = f_n / sqrt((u_long * u_long + u_lat * u_lat) + reg2);
        for (i = 0; i < 3; ++i) {
            force[3 * k + i] = (-gain) * ((mu_long * u_long) * e_long[i] + (mu_lat * u_lat) * e_lat[i]);
        }
        load[t] += f_n;
        acc_long[t] += f_n * s_long;
        acc_lat[t] += f_n * s_lat;
        acc_scrub[t] += f_n * dot3_pair(v_flip, e_long);
    }
    for (i = 0; i < N_TRACKS; ++i) {
        const double den = at_least(load[i], 1e-9);
        slip[2 * i] = acc_long[i] / den;
        slip[2 * i + 1] = acc_lat[i] / den;
        scrub[i] = acc_scrub[i] / den;
    }
    return 0;
}
