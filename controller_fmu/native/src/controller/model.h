/*
 * The adaptive MTN output-feedback tracking controller of Sun et al. (2023), in C: the
 * model of the native controller FMU. It is a transcription of the Python core,
 * mtn_fmu/controller.py (the reference implementation), sample for sample; see model.c.
 *
 * The order n and degree t are compile-time constants (MTN_N, MTN_T, MTN_TERMS from the
 * generated variables.h); everything else is a parameter of the FMU.
 */
#ifndef MTN_CONTROLLER_MODEL_H
#define MTN_CONTROLLER_MODEL_H

#include "model_api.h"

#define CTRL_N MTN_N
#define CTRL_TERMS MTN_TERMS
#define CTRL_FILTER_MAX 3 /* filter.order in 1..3 */
#define CTRL_REF_MAX 8    /* reference.order in n..8 */
#define CTRL_HEAD 7 /* k, initialised, saturated, zn_prev, u_prev, zd_prev, prior_prev */
#define CTRL_SHAPE 4 /* the reference shaping (mtn_fmu.shaping): x_s, v_s, last y_ref, its rate */
#define CTRL_STATE_MAX                                                                    \
    (CTRL_HEAD + 4 * CTRL_FILTER_MAX + (CTRL_N + 1) + CTRL_REF_MAX + CTRL_SHAPE +          \
     CTRL_FILTER_MAX * CTRL_TERMS + 2 * CTRL_TERMS + 4 * CTRL_TERMS + 4 * CTRL_TERMS * CTRL_TERMS)

/* Everything derived from the parameter values (MTNController._precompute). */
typedef struct {
    int filter_order, ref_order;
    int external_ref, observe_error, start_from_y, zdot_from_filter, filters_at_rest;
    double h;
    int linear_observer; /* differentiator.kind: 1 linear, 0 levant */
    double obs_f[CTRL_N + 1][CTRL_N + 1], obs_gain[CTRL_N + 1]; /* linear: z' = F z + l y */
    double gains[CTRL_N + 1];
    double exponents[CTRL_N];
    double taylor[CTRL_N + 1][CTRL_N + 1]; /* taylor[i][j - 2]: weight of z_hat[i + j] */
    int taylor_count[CTRL_N + 1];
    double inv_sigma[CTRL_N];
    double sigma_n, sigma_dot, u_scale;
    double lambda[CTRL_N]; /* Lambda_1 .. Lambda_{n-1} */
    double fa, fb0, fb1, theta;
    double cascade[CTRL_FILTER_MAX][CTRL_FILTER_MAX + 2];
    double decay, pq_gain, gamma, adapt, adapt_s, w_norm_max, k, u_min, u_max;
    int least_squares; /* estimator.law: 0 gradient, 1 least_squares */
    double ridge, w1_min, w1_max;
    double prior[CTRL_N]; /* the prior A_n/B_n = sum prior_i z_i, scaled (a_i / u_scale) */
    double w_prior0;      /* the prior's constant term of w1 (scaled 1/B_n) */
    double ref_ad[CTRL_REF_MAX][CTRL_REF_MAX], ref_bd[CTRL_REF_MAX], ref_row[CTRL_REF_MAX];
    double ref_in;
    int shaping;                /* reference.max_rate or reference.max_accel > 0 */
    double max_rate, max_accel; /* the shaping's limits (0: none) */
    int lead;                   /* reference.lead: 0, 1 or 2 */
    double lead_c1, lead_c2;    /* its coefficients (mtn_fmu.shaping.lead_coefficients) */
    double inv_b_init;
} CtrlDerived;

/* offsets of the blocks of the flat state vector: the layout of mtn_fmu.controller.StateLayout */
typedef struct {
    int zn_f, u_f, zd_f, prior_f, z_hat, x_ref, shape, eta_f, eta_prev, eta_now, weights, q, p;
    int scalar_end, size;
} CtrlLayout;

struct ModelDataTag {
    int built;  /* derived and layout are valid */
    int failed; /* diverged: refuse until reset or restored */
    int parent[CTRL_TERMS], var[CTRL_TERMS]; /* eta[i] = eta[parent[i]] * zs[var[i]] */
    CtrlDerived d;
    CtrlLayout lay;
    double state[CTRL_STATE_MAX];
    double saved[CTRL_STATE_MAX]; /* rollback of a step of several samples */
    double scratch[4 * CTRL_TERMS * CTRL_TERMS]; /* P + rho I and its Cholesky factor */
};

#endif
