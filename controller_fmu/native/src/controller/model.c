/*
 * The MTN controller, transcribed from the Python core (mtn_fmu/controller.py,
 * mtn_fmu/differentiator.py, mtn_fmu/basis.py, mtn_fmu/parameters.py) operation for
 * operation, so that fed the same samples it computes the same numbers:
 *
 * - the state is one vector of doubles with the Python StateLayout (so a serialised FMU
 *   state carries ControllerState bytes the Python core can load);
 * - every scalar floating-point expression is evaluated in the order Python evaluates
 *   it; where the core calls BLAS through NumPy (the filter cascade, the estimator's dot
 *   products, matrix-vector products and rank-one updates), plain loops: OpenBLAS's fused
 *   and SIMD summation order is not reproduced, and need not be, the differences stay at
 *   the last bits (see below);
 * - the reference prefilter is discretised by linalg_zoh (see linalg.c);
 * - the reference shaping is mtn_fmu/shaping.py's TrajectoryShaper.step (shape_step).
 *
 * The sign function of the differentiator makes the chattering trajectory depend on the
 * last bit of its input: the observer state (z_hat) and the reference (x_d) are computed
 * bit for bit as in Python, and the estimator/control outputs agree to rounding.
 */
#include "fmu_types.h"
#include "model.h"
#include "linalg.h"

#include <math.h>
#include <string.h>

#define N CTRL_N
#define NN CTRL_TERMS

static const double LEVANT_LAMBDAS[6] = {1.1, 1.5, 2.0, 3.0, 5.0, 8.0};

/* -------------------------------------------------------------------------------------- */
/* the MTN basis (9)-(11): graded by degree, lexicographic within a degree                */
/* -------------------------------------------------------------------------------------- */

static void basis_recursion(ModelData *m) {
    int exps[NN][N];
    int count = 0, degree, i, j;
    memset(exps, 0, sizeof(exps));
    for (degree = 0; degree <= MTN_T; degree++) {
        /* combinations with replacement of the n variables, `degree` at a time */
        int combo[MTN_T + 1];
        for (i = 0; i < degree; i++) combo[i] = 0;
        for (;;) {
            for (i = 0; i < N; i++) exps[count][i] = 0;
            for (i = 0; i < degree; i++) exps[count][combo[i]]++;
            count++;
            /* next combination in lexicographic order */
            i = degree - 1;
            while (i >= 0 && combo[i] == N - 1) i--;
            if (i < 0) break;
            combo[i]++;
            for (j = i + 1; j < degree; j++) combo[j] = combo[i];
        }
    }
    /* every term but the constant is a parent term times its last variable */
    m->parent[0] = -1;
    m->var[0] = -1;
    for (i = 1; i < NN; i++) {
        int parent[N], var = 0, k;
        for (k = 0; k < N; k++)
            if (exps[i][k]) var = k;
        for (k = 0; k < N; k++) parent[k] = exps[i][k];
        parent[var]--;
        for (j = 0; j < i; j++) {
            for (k = 0; k < N && exps[j][k] == parent[k]; k++) {
            }
            if (k == N) break;
        }
        m->parent[i] = j;
        m->var[i] = var;
    }
}

/* -------------------------------------------------------------------------------------- */
/* parameters: the rules and messages of mtn_fmu/parameters.py                            */
/* -------------------------------------------------------------------------------------- */

static int fail_real(char *msg, size_t size, const char *name, const char *rule, double value) {
    char text[40];
    fmu_repr(value, text, sizeof(text));
    msg[0] = '\0';
    fmu_append(msg, size, "%s %s, got %s", name, rule, text);
    return 0;
}

static int finite_positive(char *msg, size_t size, const char *name, double value) {
    if (isfinite(value) && value > 0) return 1;
    return fail_real(msg, size, name, "must be a finite number > 0", value);
}

static int finite(char *msg, size_t size, const char *name, double value) {
    if (isfinite(value)) return 1;
    return fail_real(msg, size, name, "must be a finite number", value);
}

/* The Enumeration vr must hold one of its items (fmu.c refuses any other value when it is
   set, but a state is checked here too); *value receives it (the ITEM_* constants of
   variables.h). The message is the Python core's, with the FMU's integers. */
static int choice(char *msg, size_t size, const FmuValues *v, int vr, int *value) {
    const FmuVariable *var = &MODEL_VARIABLES[vr];
    int k;
    if (v->integer[vr] >= 1 && v->integer[vr] <= var->item_count) {
        *value = v->integer[vr];
        return 1;
    }
    msg[0] = '\0';
    fmu_append(msg, size, "%s must be one of (", var->name);
    for (k = 1; k <= var->item_count; k++)
        fmu_append(msg, size, "%s%d ('%s')", k > 1 ? ", " : "", k, var->items[k - 1]);
    fmu_append(msg, size, "), got %d", v->integer[vr]);
    return 0;
}

/* Whether c_1 + c_2 s + .. + c_m s^(m-1) + s^m has all roots in Re s < 0: the Routh
   array of the monic polynomial has a positive first column. */
static int is_hurwitz(const double *c, int m) {
    double rows[2][CTRL_N + 2];
    int width = m / 2 + 1, k, r;
    if (m == 0) return 1;
    for (k = 0; k < CTRL_N + 2; k++) rows[0][k] = rows[1][k] = 0.0;
    /* coefficients from the highest power: a_0 = 1, a_1 = c_m, .., a_m = c_1 */
    for (k = 0; k <= m; k++) {
        const double a = k == 0 ? 1.0 : c[m - k];
        rows[k % 2][k / 2] = a;
    }
    for (r = 1; r <= m; r++) {
        double next[CTRL_N + 2];
        const double lead = rows[1][0];
        if (!(lead > 0.0)) return 0;
        for (k = 0; k < width; k++) {
            const double upper = k + 1 < CTRL_N + 2 ? rows[0][k + 1] : 0.0;
            const double lower = k + 1 < CTRL_N + 2 ? rows[1][k + 1] : 0.0;
            next[k] = (lead * upper - rows[0][0] * lower) / lead;
        }
        for (k = width; k < CTRL_N + 2; k++) next[k] = 0.0;
        memcpy(rows[0], rows[1], sizeof(rows[0]));
        memcpy(rows[1], next, sizeof(next));
    }
    return rows[0][0] > 0.0 || m == 0;
}

/* The linear discrete-time differentiator (mtn_fmu.differentiator.linear_observer): the
   predictor z(k+1) = F z(k) + l y_k of n + 1 integrators with all poles at exp(-omega h),
   the gain l from Ackermann's formula in closed form, the same operations in the same order. */
static void linear_observer(double omega, double h, double f[N + 1][N + 1], double gain[N + 1]) {
    const int m = N + 1;
    const double z0 = exp(-omega * h);
    double c[N + 2], stirling[N + 1], fact[N + 1], n_fact;
    long long st[N + 2], nxt[N + 2];
    int i, j, k, r, len = 1;
    /* c_k = comb(m, k) (-z0)^(m - k) */
    for (k = 0; k <= m; k++) {
        double binom = 1.0;
        int q;
        for (q = 0; q < k; q++) binom = binom * (double)(m - q) / (double)(q + 1);
        c[k] = binom * pow(-z0, (double)(m - k));
    }
    /* signed Stirling numbers of the first kind s(n, j): the falling factorial's coefficients */
    st[0] = 1;
    for (r = 0; r < N; r++) {
        for (j = 0; j <= len; j++) nxt[j] = 0;
        for (j = 0; j < len; j++) {
            nxt[j + 1] += st[j];
            nxt[j] -= (long long)r * st[j];
        }
        len++;
        for (j = 0; j < len; j++) st[j] = nxt[j];
    }
    for (j = 0; j <= N; j++) stirling[j] = (double)st[j];
    fact[0] = 1.0;
    for (j = 1; j <= N; j++) fact[j] = fact[j - 1] * (double)j;
    n_fact = fact[N];
    for (i = 0; i < m; i++) {
        double g = 0.0;
        for (k = 0; k <= m; k++) {
            double inner = 0.0;
            for (j = i; j < m; j++) {
                const double weight = stirling[j] * fact[j] / (fact[j - i] * n_fact);
                double power = 1.0;
                int e;
                for (e = 0; e < j - i; e++) power *= (double)k;
                inner += power * weight;
            }
            g += c[k] * inner;
        }
        gain[i] = g / pow(h, (double)i);
    }
    for (i = 0; i < m; i++) {
        for (j = 0; j < m; j++) f[i][j] = j >= i ? pow(h, (double)(j - i)) / fact[j - i] : 0.0;
        f[i][0] -= gain[i];
    }
}

/* Validate the parameter values in the order mtn_fmu.parameters raises and derive
   everything a sample needs (MTNController._precompute). 1 if valid, else 0 and msg. */
static int derive(const FmuValues *v, CtrlDerived *d, char *msg, size_t size) {
    const double h = v->real[VR_SAMPLE_TIME];
    const double L = v->real[VR_DIFFERENTIATOR_L];
    const double bandwidth = v->real[VR_REFERENCE_BANDWIDTH];
    const int ref_order = v->integer[VR_REFERENCE_ORDER];
    const double max_rate = v->real[VR_REFERENCE_MAX_RATE];
    const double max_accel = v->real[VR_REFERENCE_MAX_ACCEL];
    const int lead = v->integer[VR_REFERENCE_LEAD];
    const double theta = v->real[VR_FILTER_THETA];
    const int filter_order = v->integer[VR_FILTER_ORDER];
    const double beta_f = v->real[VR_ESTIMATOR_BETA_F], gamma = v->real[VR_ESTIMATOR_GAMMA];
    const double ell = v->real[VR_ESTIMATOR_ELL], beta_s = v->real[VR_ESTIMATOR_BETA_S];
    const double gain = v->real[VR_ESTIMATOR_GAIN], inv_b_init = v->real[VR_ESTIMATOR_INV_B_INIT];
    const double w_norm_max = v->real[VR_ESTIMATOR_W_NORM_MAX];
    const double ridge = v->real[VR_ESTIMATOR_RIDGE], inv_b_min = v->real[VR_ESTIMATOR_INV_B_MIN];
    const double inv_b_max = v->real[VR_ESTIMATOR_INV_B_MAX];
    const double bandwidth_obs = v->real[VR_DIFFERENTIATOR_BANDWIDTH];
    double prior[N];
    const double k = v->real[VR_CONTROL_K];
    const double u_min = v->real[VR_CONTROL_U_MIN], u_max = v->real[VR_CONTROL_U_MAX];
    const double u_scale = v->real[VR_SCALING_U_SCALE];
    double sig[N + 1], lam[N], bound, a, coeffs[CTRL_REF_MAX + 1];
    double a_mat[CTRL_REF_MAX * CTRL_REF_MAX], b_vec[CTRL_REF_MAX], ad[CTRL_REF_MAX * CTRL_REF_MAX];
    double bd[CTRL_REF_MAX];
    int kind, input, mode, start, fstart, zdot, law, i, j, status;
    char name[64], text[40];

    memset(d, 0, sizeof(*d));
    /* parameters_from_values: the top-level parameter must be finite */
    if (!isfinite(h)) return fail_real(msg, size, "sample_time", "must be finite", h);
    /* DifferentiatorParameters */
    if (!choice(msg, size, v, VR_DIFFERENTIATOR_KIND, &kind))
        return 0;
    if (!finite_positive(msg, size, "differentiator.bandwidth", bandwidth_obs)) return 0;
    if (!finite_positive(msg, size, "differentiator.L", L)) return 0;
    if (!choice(msg, size, v, VR_DIFFERENTIATOR_INPUT, &input))
        return 0;
    /* ReferenceParameters */
    if (!choice(msg, size, v, VR_REFERENCE_MODE, &mode)) return 0;
    if (!finite_positive(msg, size, "reference.bandwidth", bandwidth)) return 0;
    if (!choice(msg, size, v, VR_REFERENCE_START, &start)) return 0;
    for (i = 0; i < 2; i++) {
        const char *what = i ? "reference.max_accel" : "reference.max_rate";
        const double limit = i ? max_accel : max_rate;
        if (!(isfinite(limit) && limit >= 0))
            return fail_real(msg, size, what, "must be a finite number >= 0 (0: no limit)", limit);
        if (!(limit == 0 || mode == ITEM_REFERENCE_MODE_FILTER))
            return fail_real(msg, size, what,
                             "shapes the filtered reference: it must be 0 with reference.mode "
                             "'external'",
                             limit);
    }
    if (!(lead >= 0 && lead <= 2)) {
        msg[0] = '\0';
        fmu_append(msg, size, "reference.lead must be 0, 1 or 2, got %d", lead);
        return 0;
    }
    if (!(lead == 0 || max_accel > 0)) {
        msg[0] = '\0';
        fmu_append(msg, size,
                   "reference.lead makes up for the prefilter's lag with the shaped reference's "
                   "velocity and acceleration: it needs reference.max_accel > 0, got %d",
                   lead);
        return 0;
    }
    if (!(ref_order >= 1 && ref_order <= 8)) {
        msg[0] = '\0';
        fmu_append(msg, size,
                   "reference.order must be None or an integer in 1..8 (and >= n), got %d",
                   ref_order);
        return 0;
    }
    /* FilterParameters */
    if (!finite_positive(msg, size, "filter.theta", theta)) return 0;
    if (!(filter_order >= 1 && filter_order <= 3)) {
        msg[0] = '\0';
        fmu_append(msg, size, "filter.order must be 1, 2 or 3, got %d", filter_order);
        return 0;
    }
    if (!choice(msg, size, v, VR_FILTER_START, &fstart))
        return 0;
    if (!choice(msg, size, v, VR_FILTER_ZDOT_SOURCE, &zdot))
        return 0;
    /* EstimatorParameters */
    if (!finite_positive(msg, size, "estimator.beta_f", beta_f)) return 0;
    if (!finite_positive(msg, size, "estimator.gamma", gamma)) return 0;
    if (!finite_positive(msg, size, "estimator.ell", ell)) return 0;
    if (!finite_positive(msg, size, "estimator.gain", gain)) return 0;
    if (!finite_positive(msg, size, "estimator.w_norm_max", w_norm_max)) return 0;
    if (!finite_positive(msg, size, "estimator.ridge", ridge)) return 0;
    if (!choice(msg, size, v, VR_ESTIMATOR_LAW, &law)) return 0;
    if (!(isfinite(beta_s) && beta_s >= 0))
        return fail_real(msg, size, "estimator.beta_s", "must be a finite number >= 0", beta_s);
    if (!finite(msg, size, "estimator.inv_b_init", inv_b_init)) return 0;
    for (i = 0; i < VR_ESTIMATOR_A_OVER_B_INIT_COUNT; i++) {
        prior[i] = v->real[VR_ESTIMATOR_A_OVER_B_INIT_FIRST + i];
        name[0] = '\0';
        fmu_append(name, sizeof(name), "estimator.a_over_b_init[%d]", i + 1);
        if (!finite(msg, size, name, prior[i])) return 0;
    }
    if (!(isfinite(inv_b_min) && inv_b_min >= 0))
        return fail_real(msg, size, "estimator.inv_b_min", "must be a finite number >= 0",
                         inv_b_min);
    if (!(inv_b_max > inv_b_min))
        return fail_real(msg, size, "estimator.inv_b_max", "must be > estimator.inv_b_min",
                         inv_b_max);
    /* ControlParameters (error_pole is not a parameter of the FMU: its default is valid) */
    if (!finite_positive(msg, size, "control.k", k)) return 0;
    for (i = 0; i < VR_CONTROL_LAMBDA_COUNT; i++) {
        lam[i] = v->real[VR_CONTROL_LAMBDA_FIRST + i];
        name[0] = '\0';
        fmu_append(name, sizeof(name), "control.Lambda[%d]", i + 1);
        if (!finite(msg, size, name, lam[i])) return 0;
    }
    if (!is_hurwitz(lam, VR_CONTROL_LAMBDA_COUNT)) {
        msg[0] = '\0';
        fmu_append(msg, size, "control.Lambda must be Hurwitz, got (");
        for (i = 0; i < VR_CONTROL_LAMBDA_COUNT; i++) {
            fmu_repr(lam[i], text, sizeof(text));
            fmu_append(msg, size, "%s%s", i ? ", " : "", text);
        }
        fmu_append(msg, size, VR_CONTROL_LAMBDA_COUNT == 1 ? ",)" : ")");
        return 0;
    }
    if (isnan(u_min)) return fail_real(msg, size, "control.u_min", "must not be NaN", u_min);
    if (isnan(u_max)) return fail_real(msg, size, "control.u_max", "must not be NaN", u_max);
    if (!(u_min < u_max))
        return fail_real(msg, size, "control.u_min", "must be < control.u_max", u_min);
    /* ScalingParameters (y_scale and rate are not parameters of the FMU) */
    if (!finite_positive(msg, size, "scaling.u_scale", u_scale)) return 0;
    for (i = 0; i < VR_SCALING_Z_SCALE_COUNT; i++) {
        sig[i] = v->real[VR_SCALING_Z_SCALE_FIRST + i];
        name[0] = '\0';
        fmu_append(name, sizeof(name), "scaling.z_scale[%d]", i + 1);
        if (!finite_positive(msg, size, name, sig[i])) return 0;
    }
    /* ApproximatorParameters (tuning of the comparison approximators, unused by the MTN) */
    if (!finite_positive(msg, size, "approximator.rbf_width", v->real[VR_APPROXIMATOR_RBF_WIDTH]))
        return 0;
    if (!finite_positive(msg, size, "approximator.rbf_span", v->real[VR_APPROXIMATOR_RBF_SPAN]))
        return 0;
    if (!finite_positive(msg, size, "approximator.bp_init", v->real[VR_APPROXIMATOR_BP_INIT]))
        return 0;
    if (!(isfinite(v->real[VR_APPROXIMATOR_BP_RATE]) && v->real[VR_APPROXIMATOR_BP_RATE] >= 0))
        return fail_real(msg, size, "approximator.bp_rate", "must be a finite number >= 0",
                         v->real[VR_APPROXIMATOR_BP_RATE]);
    if (!(v->integer[VR_APPROXIMATOR_BP_SEED] >= 0)) {
        msg[0] = '\0';
        fmu_append(msg, size, "approximator.bp_seed must be an integer >= 0, got %d",
                   v->integer[VR_APPROXIMATOR_BP_SEED]);
        return 0;
    }
    /* MTNParameters */
    if (!finite_positive(msg, size, "sample_time", h)) return 0;
    /* gradient: lambda_max(P) <= beta_f / ell; least squares: (P + ridge I)^-1 P < I */
    bound = law == ITEM_ESTIMATOR_LAW_GRADIENT ? h * gain * beta_s * beta_f / ell : h * gain * beta_s;
    if (!(bound < 2.0)) {
        fmu_repr(gain, text, sizeof(text));
        msg[0] = '\0';
        fmu_append(msg, size, "estimator.gain too large for sample_time: %s = %.3g must be < 2, got %s",
                   law == ITEM_ESTIMATOR_LAW_GRADIENT ? "h*gain*beta_s*beta_f/ell" : "h*gain*beta_s", bound, text);
        return 0;
    }
    /* check_structure */
    if (ref_order < N) {
        msg[0] = '\0';
        fmu_append(msg, size, "reference.order must be >= n = %d, got %d", N, ref_order);
        return 0;
    }

    /* _precompute */
    d->h = h;
    d->linear_observer = kind == ITEM_DIFFERENTIATOR_KIND_LINEAR;
    linear_observer(bandwidth_obs, h, d->obs_f, d->obs_gain);
    for (i = 1; i <= N + 1; i++) d->gains[i - 1] = LEVANT_LAMBDAS[N + 1 - i] * pow(L, 1.0 / (N + 2 - i));
    for (i = 0; i < N; i++) d->exponents[i] = (double)(N - i) / (double)(N - i + 1);
    for (i = 0; i <= N; i++) {
        double factorial = 1.0;
        d->taylor_count[i] = 0;
        if (!v->integer[VR_DIFFERENTIATOR_TAYLOR]) continue;
        for (j = 2; j < N + 1 - i; j++) {
            int f;
            factorial = 1.0;
            for (f = 2; f <= j; f++) factorial *= (double)f;
            d->taylor[i][j - 2] = pow(h, (double)j) / factorial;
            d->taylor_count[i]++;
        }
    }
    for (i = 0; i < N; i++) d->inv_sigma[i] = 1.0 / sig[i];
    d->sigma_n = sig[N - 1];
    d->sigma_dot = sig[N];
    d->u_scale = u_scale;
    for (i = 0; i < N - 1; i++) d->lambda[i] = lam[i];
    a = exp(-h / theta);
    d->fa = a;
    d->fb0 = 1.0 - theta * (1.0 - a) / h;
    d->fb1 = (1.0 - a) - d->fb0;
    d->theta = theta;
    d->filter_order = filter_order;
    {
        /* _cascade_matrix: rows over [stage_1 .. stage_m, eta_prev, eta_now] */
        double old_in[CTRL_FILTER_MAX + 2], new_in[CTRL_FILTER_MAX + 2];
        const int width = filter_order + 2;
        for (j = 0; j < width; j++) old_in[j] = new_in[j] = 0.0;
        old_in[filter_order] = 1.0;
        new_in[filter_order + 1] = 1.0;
        for (i = 0; i < filter_order; i++) {
            for (j = 0; j < width; j++) {
                const double own = j == i ? 1.0 : 0.0;
                d->cascade[i][j] = a * own + d->fb0 * new_in[j] + d->fb1 * old_in[j];
            }
            for (j = 0; j < width; j++) {
                old_in[j] = j == i ? 1.0 : 0.0;
                new_in[j] = d->cascade[i][j];
            }
        }
    }
    d->filters_at_rest = fstart == ITEM_FILTER_START_REST;
    d->decay = exp(-ell * h);
    d->pq_gain = beta_f * (1.0 - d->decay) / ell;
    d->gamma = gamma;
    d->adapt = h * gain;
    d->adapt_s = h * gain * beta_s;
    d->least_squares = law == ITEM_ESTIMATOR_LAW_LEAST_SQUARES;
    d->ridge = ridge;
    d->w1_min = inv_b_min * (sig[N] / u_scale);
    d->w1_max = inv_b_max * (sig[N] / u_scale);
    for (i = 0; i < N; i++) d->prior[i] = prior[i] / u_scale;
    d->w_prior0 = inv_b_init * (sig[N] / u_scale);
    d->w_norm_max = w_norm_max;
    d->k = k;
    d->u_min = u_min;
    d->u_max = u_max;
    d->external_ref = mode == ITEM_REFERENCE_MODE_EXTERNAL;
    d->observe_error = input == ITEM_DIFFERENTIATOR_INPUT_ERROR;
    d->start_from_y = start == ITEM_REFERENCE_START_MEASUREMENT;
    d->zdot_from_filter = zdot == ITEM_FILTER_ZDOT_SOURCE_FILTER;
    d->inv_b_init = inv_b_init;
    /* prefilter w^m/(s + w)^m, phase-variable form, exact zero-order-hold discretisation */
    d->ref_order = ref_order;
    for (i = 0; i < ref_order; i++) {
        /* hurwitz_from_pole(m + 1, w): comb(m, i) w^(m - i) */
        double binom = 1.0;
        int q;
        for (q = 0; q < i; q++) binom = binom * (double)(ref_order - q) / (double)(q + 1);
        coeffs[i] = binom * pow(bandwidth, (double)(ref_order - i));
    }
    for (i = 0; i < ref_order * ref_order; i++) a_mat[i] = 0.0;
    for (i = 0; i + 1 < ref_order; i++) a_mat[i * ref_order + i + 1] = 1.0;
    for (j = 0; j < ref_order; j++) a_mat[(ref_order - 1) * ref_order + j] = -coeffs[j];
    for (i = 0; i < ref_order; i++) b_vec[i] = 0.0;
    b_vec[ref_order - 1] = pow(bandwidth, (double)ref_order);
    status = linalg_zoh(ref_order, a_mat, b_vec, h, ad, bd);
    if (status != 0) {
        char t1[40], t2[40];
        fmu_repr(bandwidth, t1, sizeof(t1));
        fmu_repr(h, t2, sizeof(t2));
        msg[0] = '\0';
        fmu_append(msg, size,
                   "the reference prefilter cannot be discretised (reference.bandwidth = %s, "
                   "sample_time = %s)",
                   t1, t2);
        return 0;
    }
    for (i = 0; i < ref_order; i++) {
        for (j = 0; j < ref_order; j++) d->ref_ad[i][j] = ad[i * ref_order + j];
        d->ref_bd[i] = bd[i];
        d->ref_row[i] = a_mat[(ref_order - 1) * ref_order + i];
    }
    d->ref_in = b_vec[ref_order - 1];
    d->max_rate = max_rate;
    d->max_accel = max_accel;
    d->shaping = max_rate > 0 || max_accel > 0;
    d->lead = lead;
    d->lead_c1 = lead ? (double)ref_order / bandwidth : 0.0;
    d->lead_c2 = lead == 2 ? (double)(ref_order * (ref_order - 1)) / (2.0 * pow(bandwidth, 2.0))
                           : 0.0;
    return 1;
}

static void make_layout(CtrlLayout *lay, int filter_order, int ref_order) {
    int at = CTRL_HEAD;
    lay->zn_f = at;
    at += filter_order;
    lay->u_f = at;
    at += filter_order;
    lay->zd_f = at;
    at += filter_order;
    lay->prior_f = at;
    at += filter_order;
    lay->z_hat = at;
    at += N + 1;
    lay->x_ref = at;
    at += ref_order;
    lay->shape = at;
    at += CTRL_SHAPE;
    lay->scalar_end = at;
    lay->eta_f = at;
    at += filter_order * NN;
    lay->eta_prev = at;
    at += NN;
    lay->eta_now = at;
    at += NN;
    lay->weights = at;
    at += 2 * NN;
    lay->q = at;
    at += 2 * NN;
    lay->p = at;
    at += 4 * NN * NN;
    lay->size = at;
}

static void reset_state(ModelData *m) {
    memset(m->state, 0, sizeof(m->state));
    m->state[m->lay.weights] = m->d.w_prior0;
    m->failed = 0;
}

/* -------------------------------------------------------------------------------------- */
/* one sample (MTNController.step)                                                        */
/* -------------------------------------------------------------------------------------- */

/* the Levant differentiator (8), Livne & Levant's discretisation (differentiator_step) */
static void differentiator_step(const CtrlDerived *d, const double z[N + 1], double y,
                                double out[N + 1]) {
    double target = y, err;
    int i, j;
    for (i = 0; i < N; i++) {
        const double zi = z[i];
        double v, acc;
        err = target - zi;
        if (err > 0.0)
            v = d->gains[i] * pow(err, d->exponents[i]) + z[i + 1];
        else if (err < 0.0)
            v = z[i + 1] - d->gains[i] * pow(-err, d->exponents[i]);
        else
            v = z[i + 1];
        acc = zi + d->h * v;
        for (j = 0; j < d->taylor_count[i] && i + 2 + j <= N; j++)
            acc += d->taylor[i][j] * z[i + 2 + j];
        out[i] = acc;
        target = v;
    }
    err = target - z[N];
    out[N] = z[N] + (err > 0.0 ? d->h * d->gains[N] : err < 0.0 ? -d->h * d->gains[N] : 0.0);
}

/* steps 2-4: regressor, filters (16)-(19), F (20), P and Q (21), S (24) */
static void observe(ModelData *m, double *head, const double z[N + 1], double prior_now,
                    double eta[NN], double s_err[2 * NN]) {
    const CtrlDerived *d = &m->d;
    const CtrlLayout *lay = &m->lay;
    double *st = m->state;
    double *eta_f = st + lay->eta_f, *eta_prev = st + lay->eta_prev, *eta_now = st + lay->eta_now;
    double *w = st + lay->weights, *q = st + lay->q, *p = st + lay->p;
    double *zn_f = head + lay->zn_f, *u_f = head + lay->u_f, *zd_f = head + lay->zd_f;
    double *pr_f = head + lay->prior_f;
    double zs[N], psi[2 * NN], filtered[CTRL_FILTER_MAX * NN];
    const int fo = d->filter_order, width = fo + 2;
    const double initialised = head[1];
    double zn_prev = head[3], u_prev = head[4], zd_prev = head[5], prior_prev = head[6];
    double zn_in, zn_old, zd_in, zd_old, pr_in, pr_old, u_in, u_old, u_b0, u_b1, u_theta, zdot;
    double dot, g, gu;
    int i, j, c;

    for (i = 0; i < N; i++) zs[i] = z[i] * d->inv_sigma[i];
    eta[0] = 1.0;
    for (i = 1; i < NN; i++) eta[i] = eta[m->parent[i]] * zs[m->var[i]];
    if (!initialised) {
        for (i = 0; i < NN; i++) eta_prev[i] = eta[i];
        zn_prev = z[N - 1];
        zd_prev = z[N];
        prior_prev = prior_now;
        if (d->filters_at_rest) {
            for (j = 0; j < fo; j++)
                for (i = 0; i < NN; i++) eta_f[j * NN + i] = eta[i];
            for (j = 0; j < fo; j++) {
                zn_f[j] = zn_prev;
                zd_f[j] = zd_prev;
                pr_f[j] = prior_prev;
            }
        }
    }
    /* the stages of eta in one product: [stages, eta_prev, eta_now] are contiguous */
    for (i = 0; i < NN; i++) eta_now[i] = eta[i];
    for (j = 0; j < fo; j++) {
        for (i = 0; i < NN; i++) {
            double acc = 0.0;
            for (c = 0; c < width; c++) acc += d->cascade[j][c] * eta_f[c * NN + i];
            filtered[j * NN + i] = acc;
        }
    }
    memcpy(eta_f, filtered, sizeof(double) * (size_t)(fo * NN));

    zn_in = z[N - 1];
    zn_old = zn_prev;
    zd_in = z[N];
    zd_old = zd_prev;
    pr_in = prior_now;
    pr_old = prior_prev;
    /* u is held over the sample: the first stage is exact for a zero-order hold */
    u_in = u_prev;
    u_old = u_prev;
    u_b0 = 1.0 - d->fa;
    u_b1 = 0.0;
    for (j = 0; j < fo; j++) {
        const double zn_new = d->fa * zn_f[j] + d->fb0 * zn_in + d->fb1 * zn_old;
        const double zd_new = d->fa * zd_f[j] + d->fb0 * zd_in + d->fb1 * zd_old;
        const double pr_new = d->fa * pr_f[j] + d->fb0 * pr_in + d->fb1 * pr_old;
        const double u_new = d->fa * u_f[j] + u_b0 * u_in + u_b1 * u_old;
        zn_old = zn_f[j];
        zd_old = zd_f[j];
        pr_old = pr_f[j];
        u_old = u_f[j];
        zn_f[j] = zn_new;
        zd_f[j] = zd_new;
        pr_f[j] = pr_new;
        u_f[j] = u_new;
        zn_in = zn_new;
        zd_in = zd_new;
        pr_in = pr_new;
        u_in = u_new;
        u_b0 = d->fb0;
        u_b1 = d->fb1;
    }
    u_theta = u_f[fo - 1];
    head[6] = prior_now;
    if (d->zdot_from_filter) {
        const double last_in = fo > 1 ? zn_f[fo - 2] : z[N - 1];
        zdot = (last_in - zn_f[fo - 1]) / d->theta / d->sigma_dot;
    } else {
        zdot = zd_f[fo - 1] / d->sigma_dot;
    }
    for (i = 0; i < NN; i++) {
        const double eta_th = eta_f[(fo - 1) * NN + i];
        psi[i] = eta_th * zdot;
        psi[NN + i] = -eta_th;
    }

    /* F (20), P and Q (21), S = P W - Q (24): P = decay P + g psi psi^T, Q = decay Q +
       g u_theta psi, in one pass over P. (The core's BLAS calls round the rank-one update
       and the dot products differently; the difference stays at the last bits, since g
       itself comes from a dot product whose SIMD order is not reproduced.) */
    dot = 0.0;
    for (i = 0; i < 2 * NN; i++) dot += psi[i] * psi[i];
    g = d->pq_gain / (dot + d->gamma);
    /* the regression (19) of what the prior leaves: u_theta + (A/B prior)_theta */
    gu = g * (u_theta / d->u_scale + pr_f[fo - 1]);
    for (i = 0; i < 2 * NN; i++) {
        double *row = p + i * 2 * NN;
        const double gi = g * psi[i], decay = d->decay;
        double acc[4] = {0.0, 0.0, 0.0, 0.0};
        for (j = 0; j < 2 * NN; j++) row[j] = row[j] * decay + gi * psi[j];
        /* four partial sums: independent chains the processor can overlap */
        for (j = 0; j + 4 <= 2 * NN; j += 4) {
            acc[0] += row[j] * w[j];
            acc[1] += row[j + 1] * w[j + 1];
            acc[2] += row[j + 2] * w[j + 2];
            acc[3] += row[j + 3] * w[j + 3];
        }
        for (; j < 2 * NN; j++) acc[0] += row[j] * w[j];
        q[i] = q[i] * decay + gu * psi[i];
        s_err[i] = ((acc[0] + acc[1]) + (acc[2] + acc[3])) - q[i];
    }
}

typedef struct {
    double u, u_raw, z[N + 1], x_d[N + 1], e, nu, inv_b_hat, a_over_b_hat, w_norm;
    int saturated;
} CtrlOutput;

static void list_repr(const double *x, int count, char *msg, size_t size) {
    char text[40];
    int i;
    fmu_append(msg, size, "[");
    for (i = 0; i < count; i++) {
        fmu_repr(x[i], text, sizeof(text));
        fmu_append(msg, size, "%s%s", i ? ", " : "", text);
    }
    fmu_append(msg, size, "]");
}

/* the reference shaping, TrajectoryShaper.step (mtn_fmu/shaping.py): the rate- and
   acceleration-limited filter of Zanasi, Guarino Lo Bianco and Tonielli (2000), with the
   velocity limit as a clip of the acceleration and the reference's rate estimated with its
   change limited; s = [x_s, v_s, r_{k-1}, r_rate] advances with r */
static double py_min(double a, double b) { return b < a ? b : a; } /* Python's min(a, b) */
static double py_max(double a, double b) { return b > a ? b : a; } /* Python's max(a, b) */

static void shape_step(const CtrlDerived *d, double s[CTRL_SHAPE], double r) {
    const double h = d->h, rate = d->max_rate, x = s[0], v = s[1], r_prev = s[2];
    double r_rate = s[3], accel = d->max_accel, step, e, e_dot, z, z_dot, m, sign_z, sigma, a;
    double v_next;
    if (accel <= 0.0) { /* a rate limiter (both 0 never comes here: no shaping) */
        const double dx = py_min(py_max(r - x, -rate * h), rate * h);
        s[0] = x + dx;
        s[1] = dx / h;
        s[2] = r;
        s[3] = 0.0;
        return;
    }
    if (rate > 0.0) accel = py_min(accel, rate / h);
    step = accel * h;
    r_rate += py_min(py_max((r - r_prev) / h - r_rate, -step), step);
    if (rate > 0.0) r_rate = py_min(py_max(r_rate, -rate), rate);
    e = (x - r) / accel;
    e_dot = (v - r_rate) / accel;
    z = (e / h + 0.5 * e_dot) / h;
    z_dot = e_dot / h;
    m = floor(0.5 * (1.0 + sqrt(1.0 + 8.0 * fabs(z))));
    sign_z = z > 0 ? 1.0 : z < 0 ? -1.0 : 0.0;
    sigma = z_dot + z / m + 0.5 * (m - 1.0) * sign_z;
    a = -accel * py_min(py_max(sigma, -1.0), 1.0);
    if (rate > 0.0) {
        a = py_min(py_max(a, (-rate - v) / h), (rate - v) / h);
        a = py_min(py_max(a, -accel), accel);
    }
    v_next = v + h * a;
    s[0] = x + 0.5 * h * (v + v_next);
    s[1] = v_next;
    s[2] = r;
    s[3] = r_rate;
}

static FmuStatus ctrl_step(ModelData *m, double y, double y_ref, const double *ders,
                           CtrlOutput *out, char *msg, size_t size) {
    const CtrlDerived *d = &m->d;
    const CtrlLayout *lay = &m->lay;
    double *st = m->state;
    double *w = st + lay->weights, *eta_prev = st + lay->eta_prev;
    double head[CTRL_HEAD + 4 * CTRL_FILTER_MAX + CTRL_N + 1 + CTRL_REF_MAX + CTRL_SHAPE];
    double x_ref[CTRL_REF_MAX], x_d[N + 1], z_int[N + 1], z[N + 1], e_hat[N], eta[NN];
    double s_err[2 * NN], next_z[N + 1];
    double diff_input, nu, lam_e, c1, nu_s, w1_eta, w2_eta, u_bar, u_raw, u, clipped, w_norm, sum;
    double prior, ref_in, shape_next[CTRL_SHAPE];
    int i, j, saturated;
    char t1[40], t2[40];

    msg[0] = '\0';
    if (m->failed) {
        fmu_append(msg, size, "controller diverged earlier: reset or restore it");
        return FMU_DISCARD;
    }
    if (!(isfinite(y) && isfinite(y_ref))) {
        fmu_repr(y, t1, sizeof(t1));
        fmu_repr(y_ref, t2, sizeof(t2));
        fmu_append(msg, size, "non-finite input: %s, %s", t1, t2);
        return FMU_DISCARD;
    }
    if (d->external_ref) {
        for (i = 0; i < N; i++) {
            if (!isfinite(ders[i])) {
                fmu_append(msg, size, "non-finite y_ref derivatives: ");
                list_repr(ders, N, msg, size);
                return FMU_DISCARD;
            }
        }
    }
    /* _read_head: the scalars as a copy; on the first sample the observer and the
       prefilter start at rest at the measurement (or at y_ref) */
    memcpy(head, st, sizeof(double) * (size_t)lay->scalar_end);
    if (!head[1]) {
        const double start = d->start_from_y ? y : y_ref;
        head[lay->x_ref] = start;
        for (i = 1; i < d->ref_order; i++) head[lay->x_ref + i] = 0.0;
        head[lay->shape] = start;
        head[lay->shape + 1] = 0.0;
        head[lay->shape + 2] = y_ref;
        head[lay->shape + 3] = 0.0;
        head[lay->z_hat] = d->observe_error ? y - start : y;
        for (i = 1; i <= N; i++) head[lay->z_hat + i] = 0.0;
    }
    for (i = 0; i < d->ref_order; i++) x_ref[i] = head[lay->x_ref + i];
    /* the prefilter's input over the sample: y_ref, or y_ref shaped to the limits */
    if (!d->shaping) {
        ref_in = y_ref;
        shape_next[0] = y_ref;
        shape_next[1] = 0.0;
        shape_next[2] = y_ref;
        shape_next[3] = 0.0;
    } else {
        const double x_now = head[lay->shape], v_now = head[lay->shape + 1];
        for (i = 0; i < CTRL_SHAPE; i++) shape_next[i] = head[lay->shape + i];
        shape_step(d, shape_next, y_ref);
        if (!d->lead) {
            ref_in = x_now;
        } else { /* TrajectoryShaper.lead_input: the mean over the sample */
            const double hh = d->h, a = (shape_next[1] - v_now) / hh;
            ref_in = x_now + 0.5 * hh * v_now + hh * hh * a / 6.0 +
                     d->lead_c1 * (v_now + 0.5 * hh * a) + d->lead_c2 * a;
        }
    }

    /* 1. reference x_d .. x_d^(n) */
    if (d->external_ref) {
        x_d[0] = y_ref;
        for (i = 0; i < N; i++) x_d[i + 1] = ders[i];
    } else if (d->ref_order > N) {
        for (i = 0; i <= N; i++) x_d[i] = x_ref[i];
    } else {
        double top = d->ref_in * ref_in;
        for (i = 0; i < d->ref_order; i++) top += d->ref_row[i] * x_ref[i];
        for (i = 0; i < N; i++) x_d[i] = x_ref[i];
        x_d[N] = top;
    }
    for (i = 0; i <= N; i++) z_int[i] = head[lay->z_hat + i];
    if (d->observe_error) {
        for (i = 0; i <= N; i++) z[i] = z_int[i] + x_d[i];
        diff_input = y - x_d[0];
    } else {
        for (i = 0; i <= N; i++) z[i] = z_int[i];
        diff_input = y;
    }
    prior = 0.0; /* Python's sum(map(mul, prior, z[:n])) */
    for (i = 0; i < N; i++) prior += d->prior[i] * z[i];
    observe(m, head, z, prior, eta, s_err);

    /* 5. control (41), corrected: u = -k nu - w1^T eta ([0, Lambda^T] e - x_d^(n)) - w2^T eta */
    for (i = 0; i < N; i++) e_hat[i] = z[i] - x_d[i];
    nu = e_hat[N - 1];
    lam_e = 0.0;
    for (i = 0; i < N - 1; i++) {
        nu += d->lambda[i] * e_hat[i];
        lam_e += d->lambda[i] * e_hat[i + 1];
    }
    c1 = (lam_e - x_d[N]) / d->sigma_dot;
    nu_s = nu / d->sigma_n;
    w1_eta = 0.0;
    w2_eta = 0.0;
    for (i = 0; i < NN; i++) {
        w1_eta += w[i] * eta[i];
        w2_eta += w[NN + i] * eta[i];
    }
    w2_eta += prior;
    u_bar = -d->k * nu_s - c1 * w1_eta - w2_eta;
    u_raw = d->u_scale * u_bar;
    clipped = d->u_min > u_raw ? d->u_min : u_raw; /* Python's max(u_raw, u_min) */
    u = d->u_max < clipped ? d->u_max : clipped;   /* min(., u_max) */
    saturated = u != u_raw;

    /* 6. adaptive law (43): W += h Gamma (Phi nu - beta_s S), Phi nu frozen when clipped */
    if (!saturated) {
        const double step_nu = d->adapt * nu_s, a1 = step_nu * c1;
        for (i = 0; i < NN; i++) w[i] += a1 * eta[i];
        for (i = 0; i < NN; i++) w[NN + i] += step_nu * eta[i];
    }
    /* the prior: S + rho (W - W_0), W_0 = [w_prior0, 0, ..] */
    for (i = 0; i < 2 * NN; i++) s_err[i] += d->ridge * w[i];
    s_err[0] += -d->ridge * d->w_prior0;
    if (d->least_squares) {
        /* _adapt_on_s, least squares: W -= h Gamma beta_s (P + rho I)^-1 S; no step in
           the sample in which rounding cost P + rho I its definiteness (LAPACK info != 0) */
        double *a = m->scratch;
        const double *p = st + lay->p;
        for (i = 0; i < 4 * NN * NN; i++) a[i] = p[i];
        for (i = 0; i < 2 * NN; i++) a[i * 2 * NN + i] += d->ridge;
        if (linalg_cholesky_solve(2 * NN, a, s_err) == 0)
            for (i = 0; i < 2 * NN; i++) w[i] += -d->adapt_s * s_err[i];
    } else {
        for (i = 0; i < 2 * NN; i++) w[i] += -d->adapt_s * s_err[i];
    }
    sum = 0.0;
    for (i = 0; i < 2 * NN; i++) sum += w[i] * w[i];
    w_norm = sqrt(sum);
    {
        /* _project: 1/B_max <= w1^T eta <= 1/B_min (scaled), the smallest change of w1,
           along eta */
        double w1_now = 0.0;
        for (i = 0; i < NN; i++) w1_now += w[i] * eta[i];
        if (w1_now < d->w1_min || w1_now > d->w1_max) {
            const double target = w1_now < d->w1_min ? d->w1_min : d->w1_max;
            double eta2 = 0.0, c;
            for (i = 0; i < NN; i++) eta2 += eta[i] * eta[i];
            c = (target - w1_now) / eta2;
            for (i = 0; i < NN; i++) w[i] += c * eta[i];
            sum = 0.0;
            for (i = 0; i < 2 * NN; i++) sum += w[i] * w[i];
            w_norm = sqrt(sum);
        }
    }

    /* 7. the prefilter advances with its input; the shaping with y_ref (without limits its
       state follows y_ref, so that setting a limit while running starts from there) */
    if (!d->external_ref) {
        for (i = 0; i < d->ref_order; i++) {
            double acc = d->ref_bd[i] * ref_in;
            for (j = 0; j < d->ref_order; j++) acc += d->ref_ad[i][j] * x_ref[j];
            head[lay->x_ref + i] = acc;
        }
        for (i = 0; i < CTRL_SHAPE; i++) head[lay->shape + i] = shape_next[i];
    }
    /* _commit: the differentiator advances with its new input; the scalars are stored */
    for (i = 0; i < NN; i++) eta_prev[i] = eta[i];
    if (d->linear_observer) {
        for (i = 0; i <= N; i++) { /* Python's sum(map(mul, row, z), g * y) */
            double acc = d->obs_gain[i] * diff_input;
            for (j = 0; j <= N; j++) acc += d->obs_f[i][j] * z_int[j];
            next_z[i] = acc;
        }
    } else {
        differentiator_step(d, z_int, diff_input, next_z);
    }
    for (i = 0; i <= N; i++) head[lay->z_hat + i] = next_z[i];
    head[0] = head[0] + 1.0;
    head[1] = 1.0;
    head[2] = (double)saturated;
    head[3] = z[N - 1];
    head[4] = u;
    head[5] = z[N];
    memcpy(st, head, sizeof(double) * (size_t)lay->scalar_end);

    out->u = u;
    out->u_raw = u_raw;
    for (i = 0; i <= N; i++) {
        out->z[i] = z[i];
        out->x_d[i] = x_d[i];
    }
    out->e = y - x_d[0];
    out->nu = nu;
    out->inv_b_hat = w1_eta * d->u_scale / d->sigma_dot;
    out->a_over_b_hat = w2_eta * d->u_scale;
    out->w_norm = w_norm;
    out->saturated = saturated;

    /* _check_divergence: the whole state, as the Python core (a block that overflows after
       u was formed would otherwise be neither finite nor marked diverged) */
    sum = 0.0;
    for (i = 0; i < lay->size; i++) sum += st[i];
    if (!(isfinite(u_raw) && w_norm <= d->w_norm_max && isfinite(sum))) {
        m->failed = 1;
        fmu_repr(u_raw, t1, sizeof(t1));
        fmu_repr(w_norm, t2, sizeof(t2));
        fmu_append(msg, size, "controller diverged at t=%.6g s: u=%s, |W|=%s",
                   (head[0] - 1.0) * d->h, t1, t2);
        return FMU_DISCARD;
    }
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------- */
/* the model API                                                                          */
/* -------------------------------------------------------------------------------------- */

void model_set_defaults(FmuValues *values) { (void)values; }

void model_reset(ModelData *m) {
    memset(m, 0, sizeof(*m));
    basis_recursion(m);
}

FmuStatus model_initialize(ModelData *m, FmuValues *values, char *message, size_t size) {
    CtrlDerived d;
    if (!derive(values, &d, message, size)) return FMU_ERROR;
    m->d = d;
    make_layout(&m->lay, d.filter_order, d.ref_order);
    m->built = 1;
    reset_state(m);
    return FMU_OK;
}

FmuStatus model_retune(ModelData *m, FmuValues *values, char *message, size_t size) {
    CtrlDerived d;
    if (!m->built) return model_initialize(m, values, message, size);
    if (!derive(values, &d, message, size)) return FMU_ERROR;
    /* the state-defining parameters are fixed: they cannot have changed */
    m->d = d;
    return FMU_OK;
}

static void write_outputs(FmuValues *v, const CtrlOutput *out) {
    int i;
    v->real[VR_U] = out->u;
    for (i = 0; i <= N; i++) {
        v->real[VR_Z_HAT_FIRST + i] = out->z[i];
        v->real[VR_X_D_FIRST + i] = out->x_d[i];
    }
    v->real[VR_E] = out->e;
    v->real[VR_NU] = out->nu;
    v->real[VR_INV_B_HAT] = out->inv_b_hat;
    v->real[VR_A_OVER_B_HAT] = out->a_over_b_hat;
    v->real[VR_W_NORM] = out->w_norm;
    v->integer[VR_SATURATED] = out->saturated;
}

/* The message of controller_fmu.variables.coarse_step_message: a communication step longer
   than sample_time is refused (the controller would hold y over several samples). */
static void coarse_step_message(double h, double sample_time, char *message, size_t size) {
    char t1[40], t2[40];
    fmu_repr(h, t1, sizeof(t1));
    fmu_repr(sample_time, t2, sizeof(t2));
    fmu_append(message, size, "communication step %s s is longer than sample_time = %s s ", t1,
               t2);
    fmu_append(message, size,
               "(%.3g samples): the controller samples y once per sample_time and cannot hold "
               "it over several samples; use a communication step <= %s s, or a controller "
               "designed for %s s (mtn-fmu tune --sample-time %s, or mtn-fmu build "
               "--parameters FILE.toml with sample_time = %s)",
               h / sample_time, t2, t1, t1, t1);
}

/* As a discrete block of sample time d.h (controller_fmu/controller_slave.py): t is the
   communication point from the experiment's start time; the step whose [t, t + h) holds
   a sample instant j d.h takes a sample with the inputs at t, the others hold the
   outputs. */
FmuStatus model_do_step(ModelData *m, FmuValues *values, double t, double h, char *message,
                        size_t size) {
    const double y = values->real[VR_Y], y_ref = values->real[VR_Y_REF];
    double ders[N], position, first;
    CtrlOutput out;
    FmuStatus status;
    char t1[40];
    int i;
    message[0] = '\0';
    if (!(h > 0.0)) {
        fmu_repr(h, t1, sizeof(t1));
        fmu_append(message, size, "the communication step must be > 0, got %s s", t1);
        return FMU_DISCARD;
    }
    /* one sample per call at most: the work of a call is bounded (issue 14) */
    if (h > m->d.h * (1.0 + MTN_SAMPLE_TOLERANCE)) {
        coarse_step_message(h, m->d.h, message, size);
        return FMU_DISCARD;
    }
    /* a sample instant j h in [t, t + h_step) (one at most): sample now, else hold */
    position = t / m->d.h;
    first = ceil(position - MTN_SAMPLE_TOLERANCE);
    if (!(first < position + h / m->d.h - MTN_SAMPLE_TOLERANCE))
        return FMU_OK; /* between samples: the outputs are held */
    for (i = 0; i < N; i++) ders[i] = values->real[VR_Y_REF_DER_FIRST + i];
    status = ctrl_step(m, y, y_ref, ders, &out, message, size);
    if (status != FMU_OK) return status;
    write_outputs(values, &out);
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------- */
/* serialised states: writing, checking and loading (issue 14)                             */
/* -------------------------------------------------------------------------------------- */

#define PORTABLE_HEAD 18 /* ControllerState: magic (6), n, t, centres, hidden, approximator (8) */

/* ControllerState.to_bytes()'s header for this build: b"MTNS4\0"; n, t, centres, hidden;
   the approximator padded to 8 bytes */
static void portable_head(unsigned char out[PORTABLE_HEAD]) {
    static const unsigned char magic[6] = {'M', 'T', 'N', 'S', '4', 0};
    const size_t length = strlen(MTN_APPROXIMATOR);
    memcpy(out, magic, 6);
    out[6] = (unsigned char)N;
    out[7] = (unsigned char)MTN_T;
    out[8] = (unsigned char)MTN_CENTRES;
    out[9] = (unsigned char)MTN_HIDDEN;
    memset(out + 10, 0, 8);
    memcpy(out + 10, MTN_APPROXIMATOR, length < 8 ? length : 8);
}

size_t model_portable_state(const ModelData *m, unsigned char *buffer, size_t size) {
    /* ControllerState.to_bytes(): the header, then the state vector as float64,
       little-endian */
    const size_t count = m->built ? (size_t)m->lay.size : 0;
    const size_t need = PORTABLE_HEAD + 8 * count;
    size_t i;
    int b;
    if (buffer == NULL || size < need) return need;
    portable_head(buffer);
    for (i = 0; i < count; i++) {
        unsigned long long bits;
        memcpy(&bits, &m->state[i], 8);
        for (b = 0; b < 8; b++)
            buffer[PORTABLE_HEAD + 8 * i + (size_t)b] = (unsigned char)(bits >> (8 * b));
    }
    return need;
}

unsigned model_state_flags(const ModelData *m) { return m->failed ? 1u : 0u; }

/* the scalar a state stores as a 0/1 flag */
static int is_flag(double x) { return x == 0.0 || x == 1.0; }

FmuStatus model_load_state(ModelData *m, const unsigned char *bytes, size_t count, unsigned flags,
                           char *message, size_t size) {
    unsigned char head[PORTABLE_HEAD];
    char text[40];
    size_t values, i;
    int b;
    double k;
    message[0] = '\0';
    if (!m->built) {
        fmu_append(message, size, "the controller is not built");
        return FMU_ERROR;
    }
    if (flags > 1u) {
        fmu_append(message, size, "unknown controller flags %u", flags);
        return FMU_ERROR;
    }
    portable_head(head);
    if (count < PORTABLE_HEAD || memcmp(bytes, head, PORTABLE_HEAD) != 0) {
        fmu_append(message, size,
                   "the controller state is not a ControllerState of this structure (n = %d, "
                   "t = %d, %s)",
                   N, MTN_T, MTN_APPROXIMATOR);
        return FMU_ERROR;
    }
    values = (count - PORTABLE_HEAD) / 8;
    if ((count - PORTABLE_HEAD) % 8 != 0 || values != (size_t)m->lay.size) {
        fmu_append(message, size,
                   "the controller state has %lu bytes of values, this configuration has %d "
                   "float64 values",
                   (unsigned long)(count - PORTABLE_HEAD), m->lay.size);
        return FMU_ERROR;
    }
    for (i = 0; i < values; i++) {
        unsigned long long bits = 0;
        for (b = 7; b >= 0; b--) bits = (bits << 8) | bytes[PORTABLE_HEAD + 8 * i + (size_t)b];
        memcpy(&m->state[i], &bits, 8);
    }
    /* the head: the sample counter k, the initialised and saturated flags */
    k = m->state[0];
    if (!(isfinite(k) && k >= 0.0 && k == floor(k) && k <= 9007199254740992.0)) {
        fmu_repr(k, text, sizeof(text));
        fmu_append(message, size, "the controller's sample counter is %s, not a whole number >= 0",
                   text);
        return FMU_ERROR;
    }
    if (!is_flag(m->state[1]) || !is_flag(m->state[2]) || (k == 0.0) != (m->state[1] == 0.0)) {
        fmu_append(message, size, "the controller's initialised and saturated flags are wrong");
        return FMU_ERROR;
    }
    /* a diverged controller keeps what diverged (it refuses every step); any other
       state is finite */
    if (!flags) {
        for (i = 0; i < values; i++) {
            if (!isfinite(m->state[i])) {
                fmu_append(message, size, "the controller state holds a non-finite value (at %lu)",
                           (unsigned long)i);
                return FMU_ERROR;
            }
        }
    }
    m->failed = (int)flags;
    return FMU_OK;
}
