/* belt.c: the six-track simulation's belt friction per contact (sim/sixtrack/robot.py explains the model).
 *
 * The numpy version in robot.py (belt_forces) is the specification; this is the same arithmetic in
 * the same order, so the same bits. numpy's einsum sums the three products of a row dot product
 * as (p0 + p2) + p1 when both rows are contiguous in memory and left to right from zero when one
 * is a strided view (a column of the link rotations); norms add the squares left to right (numpy's
 * add.reduce); per-track sums add the contacts in order (numpy's bincount). Compiled with -std=c99,
 * which keeps GCC from contracting a*b+c into a fused multiply-add.
 *
 * Per contact k (n of them): track[k] in 0..5, normal force nf[k], point pt[3k..], contact normal
 * nrm[3k..] (ground to track, any length), the track link's rotation rot[9k..] (row-major) and
 * origin org[3k..]. Body: position, velocity and angular velocity (world). Belts: speeds
 * {right, left}; flipper rate commands per track. par = {weight, mu_long, mu_lat, (slip_reg/mu_long)^2}.
 * Out: force[3k..] per contact; per track the normal load and the load-weighted slip {along, across}.
 */
#include <math.h>

#define N_TRACKS 6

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

void sixtrack_belt_forces(int n, const int *track, const double *nf, const double *pt, const double *nrm,
                          const double *rot, const double *org, const double *base_pos, const double *base_v,
                          const double *base_w, const double *belt, const double *flip_rate, const double *par,
                          double *force, double *load, double *slip) {
    const double weight = par[0], mu_long = par[1], mu_lat = par[2], reg2 = par[3];
    double per_track[N_TRACKS] = {0.0};
    double acc_long[N_TRACKS] = {0.0}, acc_lat[N_TRACKS] = {0.0};
    int k, i;
    for (k = 0; k < n; ++k) {
        per_track[track[k]] += nf[k];
    }
    for (i = 0; i < N_TRACKS; ++i) {
        load[i] = 0.0;
    }
    for (k = 0; k < n; ++k) {
        const int t = track[k];
        const double *r = rot + 9 * k, *p = pt + 3 * k;
        const double x_t[3] = {r[0], r[3], r[6]}, y_t[3] = {r[1], r[4], r[7]};
        const double nn = norm3(nrm + 3 * k);
        const double nv[3] = {nrm[3 * k] / nn, nrm[3 * k + 1] / nn, nrm[3 * k + 2] / nn};
        const double neg[3] = {-nv[0], -nv[1], -nv[2]};
        double cap = weight / at_least(per_track[t], 1e-9), f_n, m[3], d, len, belt_dir[3], rel[3], w_x_r[3];
        double v_pt[3], arm[3], y_x_arm[3], s[3], e_long[3], e_lat[3], s_long, s_lat, u_long, u_lat, gain;
        const double v_belt = (t % 2 == 0) ? belt[1] : belt[0];
        cap = cap < 1.0 ? cap : 1.0;
        f_n = nf[k] * cap;
        /* outward normal of the belt contour at the contact, and the belt surface's direction */
        d = dot3_seq(neg, y_t); /* y_t: a column of the rotation */
        for (i = 0; i < 3; ++i) {
            m[i] = neg[i] - d * y_t[i];
        }
        len = at_least(norm3(m), 1e-9);
        for (i = 0; i < 3; ++i) {
            m[i] /= len;
        }
        cross3(y_t, m, belt_dir);
        /* the contact point's velocity from the body's motion and the commanded flipper rate */
        for (i = 0; i < 3; ++i) {
            rel[i] = p[i] - base_pos[i];
            arm[i] = p[i] - org[3 * k + i];
        }
        cross3(base_w, rel, w_x_r);
        cross3(y_t, arm, y_x_arm);
        for (i = 0; i < 3; ++i) {
            v_pt[i] = base_v[i] + w_x_r[i];
            v_pt[i] += flip_rate[t] * y_x_arm[i];
            s[i] = v_pt[i] + v_belt * belt_dir[i];
        }
        d = dot3_pair(s, nv);
        for (i = 0; i < 3; ++i) {
            s[i] -= d * nv[i];
        }
        d = dot3_seq(x_t, nv);
        for (i = 0; i < 3; ++i) {
            e_long[i] = x_t[i] - d * nv[i];
        }
        len = at_least(norm3(e_long), 1e-9);
        for (i = 0; i < 3; ++i) {
            e_long[i] /= len;
        }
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
    }
    for (i = 0; i < N_TRACKS; ++i) {
        const double den = at_least(load[i], 1e-9);
        slip[2 * i] = acc_long[i] / den;
        slip[2 * i + 1] = acc_lat[i] / den;
    }
}
