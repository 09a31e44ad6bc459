/*
 * me_plant: a Model Exchange FMU stepped by CVODE in C (see me_plant.h). The sequence of FMI
 * calls is that of mtn_fmu.cosim.model_exchange.ModelExchangeStepper over FMPy's
 * fmpy.sundials.CVodeSolver, call for call:
 *
 *   do_step(t, h):  indicators; a sign flip since the last event iteration: event mode,
 *                   event iteration; CVodeReInit(t, x)   (the held input jumped)
 *                   until t + h: CVode(target = min(t + h, next time event), CV_NORMAL);
 *                   setTime; completedIntegratorStep (if needed); a root, a step event or
 *                   the time event: event mode, event iteration, CVodeReInit
 *
 * Built against SUNDIALS 6 or 7 (CVODE, the serial N_Vector, the dense matrix and linear
 * solver) by mtn_fmu.cosim.native_me, with the flags of the native FMUs.
 */
#include "me_plant.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_version.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "fmi3FunctionTypes.h"

struct mtn_me_plant {
    mtn_me_spec spec;
    int discrete;       /* nx == 0: one dummy state of derivative 0 (as FMPy) */
    sunindextype n;     /* CVODE's states: max(nx, 1) */
    SUNContext ctx;
    N_Vector x;
    N_Vector abstol;
    SUNMatrix A;
    SUNLinearSolver LS;
    void *cvode;
    double *z;          /* nz */
    double *z_before;   /* nz */
    int *roots;         /* nz */
    double time;
    int has_next_event;
    double next_event;
    size_t events;
    double *event_times;
    size_t event_cap;
    int failed;         /* an FMI call in a CVODE callback failed */
    long steps;         /* CVODE's steps and right-hand sides since creation */
    long rhs_calls;
    long steps_seen;    /* the counters of CVODE since its last CVodeReInit */
    long rhs_seen;
    char message[512];
};

static int close_to(double a, double b) {
    double scale = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
    return fabs(a - b) <= 1e-12 * (scale > 1.0 ? scale : 1.0);
}

static int fail(mtn_me_plant *p, const char *what, int status) {
    if (!p->failed) {
        snprintf(p->message, sizeof p->message, "%s returned status %d at t = %.9g s", what,
                 status, p->time);
    }
    p->failed = 1;
    return -1;
}

#define FMI2(p) ((fmi2Component)(p)->spec.instance)
#define FMI3(p) ((fmi3Instance)(p)->spec.instance)
#define V3(p) ((p)->spec.fmi_version == 3)

static int set_time(mtn_me_plant *p, double t) {
    int s = V3(p) ? (int)((fmi3SetTimeTYPE *)p->spec.set_time)(FMI3(p), t)
                  : (int)((fmi2SetTimeTYPE *)p->spec.set_time)(FMI2(p), t);
    return s > 1 ? fail(p, V3(p) ? "fmi3SetTime" : "fmi2SetTime", s) : 0;
}

static int get_states(mtn_me_plant *p, double *x) {
    size_t nx = p->spec.nx;
    int s = V3(p) ? (int)((fmi3GetContinuousStatesTYPE *)p->spec.get_states)(FMI3(p), x, nx)
                  : (int)((fmi2GetContinuousStatesTYPE *)p->spec.get_states)(FMI2(p), x, nx);
    return s > 1 ? fail(p, "getContinuousStates", s) : 0;
}

static int set_states(mtn_me_plant *p, const double *x) {
    size_t nx = p->spec.nx;
    int s = V3(p) ? (int)((fmi3SetContinuousStatesTYPE *)p->spec.set_states)(FMI3(p), x, nx)
                  : (int)((fmi2SetContinuousStatesTYPE *)p->spec.set_states)(FMI2(p), x, nx);
    return s > 1 ? fail(p, "setContinuousStates", s) : 0;
}

static int get_derivatives(mtn_me_plant *p, double *dx) {
    size_t nx = p->spec.nx;
    int s = V3(p) ? (int)((fmi3GetContinuousStateDerivativesTYPE *)p->spec.get_derivatives)(
                        FMI3(p), dx, nx)
                  : (int)((fmi2GetDerivativesTYPE *)p->spec.get_derivatives)(FMI2(p), dx, nx);
    return s > 1 ? fail(p, V3(p) ? "fmi3GetContinuousStateDerivatives" : "fmi2GetDerivatives",
                        s)
                 : 0;
}

static int get_indicators(mtn_me_plant *p, double *z) {
    size_t nz = p->spec.nz;
    int s;
    if (nz == 0) return 0;
    s = V3(p) ? (int)((fmi3GetEventIndicatorsTYPE *)p->spec.get_indicators)(FMI3(p), z, nz)
              : (int)((fmi2GetEventIndicatorsTYPE *)p->spec.get_indicators)(FMI2(p), z, nz);
    return s > 1 ? fail(p, "getEventIndicators", s) : 0;
}

static int get_nominals(mtn_me_plant *p, double *nominal) {
    size_t nx = p->spec.nx;
    int s = V3(p) ? (int)((fmi3GetNominalsOfContinuousStatesTYPE *)p->spec.get_nominals)(
                        FMI3(p), nominal, nx)
                  : (int)((fmi2GetNominalsOfContinuousStatesTYPE *)p->spec.get_nominals)(
                        FMI2(p), nominal, nx);
    return s > 1 ? fail(p, "getNominalsOfContinuousStates", s) : 0;
}

static int enter_event_mode(mtn_me_plant *p) {
    int s = V3(p) ? (int)((fmi3EnterEventModeTYPE *)p->spec.enter_event_mode)(FMI3(p))
                  : (int)((fmi2EnterEventModeTYPE *)p->spec.enter_event_mode)(FMI2(p));
    return s > 1 ? fail(p, "enterEventMode", s) : 0;
}

static int enter_continuous_time_mode(mtn_me_plant *p) {
    int s = V3(p) ? (int)((fmi3EnterContinuousTimeModeTYPE *)p->spec.enter_continuous_time_mode)(
                        FMI3(p))
                  : (int)((fmi2EnterContinuousTimeModeTYPE *)p->spec.enter_continuous_time_mode)(
                        FMI2(p));
    return s > 1 ? fail(p, "enterContinuousTimeMode", s) : 0;
}

/* One newDiscreteStates / updateDiscreteStates: *need more, *terminate. */
static int update_discrete_states(mtn_me_plant *p, int *need, int *terminate) {
    int s;
    if (V3(p)) {
        fmi3Boolean update = fmi3False, stop = fmi3False, nominals = fmi3False,
                    values = fmi3False, defined = fmi3False;
        fmi3Float64 next = 0.0;
        s = (int)((fmi3UpdateDiscreteStatesTYPE *)p->spec.update_discrete_states)(
            FMI3(p), &update, &stop, &nominals, &values, &defined, &next);
        *need = update ? 1 : 0;
        *terminate = stop ? 1 : 0;
        p->has_next_event = defined ? 1 : 0;
        p->next_event = next;
    } else {
        fmi2EventInfo info;
        memset(&info, 0, sizeof info);
        s = (int)((fmi2NewDiscreteStatesTYPE *)p->spec.update_discrete_states)(FMI2(p), &info);
        *need = info.newDiscreteStatesNeeded ? 1 : 0;
        *terminate = info.terminateSimulation ? 1 : 0;
        p->has_next_event = info.nextEventTimeDefined ? 1 : 0;
        p->next_event = info.nextEventTime;
    }
    return s > 1 ? fail(p, V3(p) ? "fmi3UpdateDiscreteStates" : "fmi2NewDiscreteStates", s) : 0;
}

static int completed_integrator_step(mtn_me_plant *p, int *event, int *terminate) {
    int s;
    if (V3(p)) {
        fmi3Boolean enter = fmi3False, stop = fmi3False;
        s = (int)((fmi3CompletedIntegratorStepTYPE *)p->spec.completed_integrator_step)(
            FMI3(p), fmi3True, &enter, &stop);
        *event = enter ? 1 : 0;
        *terminate = stop ? 1 : 0;
    } else {
        fmi2Boolean enter = fmi2False, stop = fmi2False;
        s = (int)((fmi2CompletedIntegratorStepTYPE *)p->spec.completed_integrator_step)(
            FMI2(p), fmi2True, &enter, &stop);
        *event = enter ? 1 : 0;
        *terminate = stop ? 1 : 0;
    }
    return s > 1 ? fail(p, "completedIntegratorStep", s) : 0;
}

/* Event mode has been entered: newDiscreteStates until settled, continuous-time mode. */
static int event_iteration(mtn_me_plant *p) {
    int need = 1, terminate = 0, guard = 0;
    while (need) {
        if (update_discrete_states(p, &need, &terminate)) return -1;
        if (terminate) {
            snprintf(p->message, sizeof p->message,
                     "the plant FMU asked to terminate at t = %.9g s", p->time);
            return -1;
        }
        if (++guard > 1000) {
            snprintf(p->message, sizeof p->message,
                     "the plant FMU's event iteration did not settle at t = %.9g s", p->time);
            return -1;
        }
    }
    if (p->events == p->event_cap) {
        size_t cap = p->event_cap ? 2 * p->event_cap : 64;
        double *grown = (double *)realloc(p->event_times, cap * sizeof *grown);
        if (grown == NULL) {
            snprintf(p->message, sizeof p->message, "out of memory");
            return -1;
        }
        p->event_times = grown;
        p->event_cap = cap;
    }
    p->event_times[p->events++] = p->time;
    return enter_continuous_time_mode(p);
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *data) {
    mtn_me_plant *p = (mtn_me_plant *)data;
    if (set_time(p, t)) return -1;
    if (p->discrete) {
        NV_Ith_S(ydot, 0) = 0.0;
        return 0;
    }
    if (set_states(p, NV_DATA_S(y))) return -1;
    return get_derivatives(p, NV_DATA_S(ydot));
}

static int roots(sunrealtype t, N_Vector y, sunrealtype *gout, void *data) {
    mtn_me_plant *p = (mtn_me_plant *)data;
    if (set_time(p, t)) return -1;
    if (!p->discrete && set_states(p, NV_DATA_S(y))) return -1;
    return get_indicators(p, gout);
}

#if SUNDIALS_VERSION_MAJOR >= 7
static void error_handler(int line, const char *func, const char *file, const char *msg,
                          SUNErrCode code, void *data, SUNContext ctx) {
    mtn_me_plant *p = (mtn_me_plant *)data;
    (void)line;
    (void)file;
    (void)ctx;
    snprintf(p->message, sizeof p->message, "CVODE error (code %d) in %s: %s", (int)code, func,
             msg);
}
#else
static void error_handler(int code, const char *module, const char *function, char *msg,
                          void *data) {
    mtn_me_plant *p = (mtn_me_plant *)data;
    if (code < 0) {
        snprintf(p->message, sizeof p->message, "CVODE error (code %d) in module %s, function %s: %s",
                 code, module, function, msg);
    }
}
#endif

/* The states into x, CVodeReInit at the plant's time (FMPy's CVodeSolver.reset). */
static int reset(mtn_me_plant *p) {
    if (!p->discrete && get_states(p, NV_DATA_S(p->x))) return -1;
    if (CVodeReInit(p->cvode, p->time, p->x) != CV_SUCCESS) {
        snprintf(p->message, sizeof p->message, "CVodeReInit failed at t = %.9g s", p->time);
        return -1;
    }
    p->steps_seen = p->rhs_seen = 0; /* CVodeReInit zeroes CVODE's counters */
    return 0;
}

static int signs_differ(const mtn_me_plant *p) {
    size_t i;
    for (i = 0; i < p->spec.nz; i++)
        if ((signbit(p->z[i]) != 0) != (signbit(p->z_before[i]) != 0)) return 1;
    return 0;
}

#define CHECK(call, what)                                                              \
    do {                                                                               \
        if ((call) != 0) {                                                             \
            snprintf(message, size, "%s failed", what);                                \
            mtn_me_free(p);                                                            \
            return NULL;                                                               \
        }                                                                              \
    } while (0)

MTN_ME_EXPORT mtn_me_plant *mtn_me_create(const mtn_me_spec *spec, char *message, size_t size) {
    mtn_me_plant *p = (mtn_me_plant *)calloc(1, sizeof *p);
    size_t nz = spec->nz, i;
    if (p == NULL) {
        snprintf(message, size, "out of memory");
        return NULL;
    }
    p->spec = *spec;
    p->spec.z_before = NULL;
    p->discrete = spec->nx == 0;
    p->n = (sunindextype)(p->discrete ? 1 : spec->nx);
    p->time = spec->time;
    p->has_next_event = spec->has_next_event;
    p->next_event = spec->next_event;
    p->z = (double *)calloc(nz ? nz : 1, sizeof(double));
    p->z_before = (double *)calloc(nz ? nz : 1, sizeof(double));
    p->roots = (int *)calloc(nz ? nz : 1, sizeof(int));
    if (p->z == NULL || p->z_before == NULL || p->roots == NULL) {
        snprintf(message, size, "out of memory");
        mtn_me_free(p);
        return NULL;
    }
    for (i = 0; i < nz; i++) p->z_before[i] = spec->z_before[i];
#if SUNDIALS_VERSION_MAJOR >= 7
    CHECK(SUNContext_Create(SUN_COMM_NULL, &p->ctx), "SUNContext_Create");
#else
    CHECK(SUNContext_Create(NULL, &p->ctx), "SUNContext_Create");
#endif
    p->x = N_VNew_Serial(p->n, p->ctx);
    p->abstol = N_VNew_Serial(p->n, p->ctx);
    CHECK(p->x == NULL || p->abstol == NULL, "N_VNew_Serial");
    if (p->discrete) {
        NV_Ith_S(p->x, 0) = 1.0;
        NV_Ith_S(p->abstol, 0) = 1.0;
    } else if (get_states(p, NV_DATA_S(p->x)) || get_nominals(p, NV_DATA_S(p->abstol))) {
        snprintf(message, size, "%s", p->message);
        mtn_me_free(p);
        return NULL;
    }
    for (i = 0; i < (size_t)p->n; i++) NV_Ith_S(p->abstol, i) *= spec->relative_tolerance;
    p->cvode = CVodeCreate(CV_BDF, p->ctx);
    CHECK(p->cvode == NULL, "CVodeCreate");
#if SUNDIALS_VERSION_MAJOR >= 7
    CHECK(SUNContext_ClearErrHandlers(p->ctx), "SUNContext_ClearErrHandlers");
    CHECK(SUNContext_PushErrHandler(p->ctx, error_handler, p), "SUNContext_PushErrHandler");
#else
    CHECK(CVodeSetErrHandlerFn(p->cvode, error_handler, p), "CVodeSetErrHandlerFn");
#endif
    CHECK(CVodeInit(p->cvode, rhs, p->time, p->x), "CVodeInit");
    CHECK(CVodeSetUserData(p->cvode, p), "CVodeSetUserData");
    CHECK(CVodeSVtolerances(p->cvode, spec->relative_tolerance, p->abstol), "CVodeSVtolerances");
    CHECK(CVodeRootInit(p->cvode, (int)nz, roots), "CVodeRootInit");
    p->A = SUNDenseMatrix(p->n, p->n, p->ctx);
    CHECK(p->A == NULL, "SUNDenseMatrix");
    p->LS = SUNLinSol_Dense(p->x, p->A, p->ctx);
    CHECK(p->LS == NULL, "SUNLinSol_Dense");
    CHECK(CVodeSetLinearSolver(p->cvode, p->LS, p->A), "CVodeSetLinearSolver");
    CHECK(CVodeSetMaxStep(p->cvode, spec->max_step), "CVodeSetMaxStep");
    CHECK(CVodeSetMaxNumSteps(p->cvode, spec->max_steps), "CVodeSetMaxNumSteps");
    CHECK(CVodeSetNoInactiveRootWarn(p->cvode), "CVodeSetNoInactiveRootWarn");
    return p;
}

MTN_ME_EXPORT fmi2Status mtn_me_get_real(fmi2Component plant, const fmi2ValueReference vr[],
                                         size_t n, fmi2Real values[]) {
    mtn_me_plant *p = (mtn_me_plant *)plant;
    if (V3(p))
        return (fmi2Status)((fmi3GetFloat64TYPE *)p->spec.get_real)(FMI3(p), vr, n, values, n);
    return ((fmi2GetRealTYPE *)p->spec.get_real)(FMI2(p), vr, n, values);
}

MTN_ME_EXPORT fmi2Status mtn_me_set_real(fmi2Component plant, const fmi2ValueReference vr[],
                                         size_t n, const fmi2Real values[]) {
    mtn_me_plant *p = (mtn_me_plant *)plant;
    if (V3(p))
        return (fmi2Status)((fmi3SetFloat64TYPE *)p->spec.set_real)(FMI3(p), vr, n, values, n);
    return ((fmi2SetRealTYPE *)p->spec.set_real)(FMI2(p), vr, n, values);
}

/* The input was set at a communication point: an external event where it flipped an
 * indicator; the solver restarts (the right-hand side jumped). */
static int inputs_changed(mtn_me_plant *p) {
    if (get_indicators(p, p->z)) return -1;
    if (p->spec.nz && signs_differ(p)) {
        if (enter_event_mode(p) || event_iteration(p) || get_indicators(p, p->z)) return -1;
    }
    memcpy(p->z_before, p->z, p->spec.nz * sizeof(double));
    return reset(p);
}

static fmi2Status step(mtn_me_plant *p, double t, double h) {
    const double end = t + h;
    long guard = 0;
    if (!close_to(t, p->time)) {
        snprintf(p->message, sizeof p->message, "do_step at t = %.17g, but the plant is at %.17g",
                 t, p->time);
        return fmi2Error;
    }
    if (inputs_changed(p)) return fmi2Error;
    while (!close_to(p->time, end) && p->time < end) {
        double target = end;
        sunrealtype reached = 0.0;
        int flag, state_event, step_event = 0, time_event, terminate = 0;
        if (p->has_next_event && p->next_event < end) target = p->next_event;
        if (!p->discrete && get_states(p, NV_DATA_S(p->x))) return fmi2Error;
        flag = CVode(p->cvode, target, p->x, &reached, CV_NORMAL);
        if (p->failed) return fmi2Error; /* an FMI call in a callback failed */
        if (!p->discrete && set_states(p, NV_DATA_S(p->x))) return fmi2Error;
        if (flag < 0) {
            char cvode[400];
            snprintf(cvode, sizeof cvode, "%.399s", p->message);
            snprintf(p->message, sizeof p->message,
                     "the ME plant's solver failed at t = %.9g s: %.399s", p->time,
                     cvode[0] ? cvode : "CVode failed");
            return fmi2Error;
        }
        {
            long nst = 0, nfe = 0;
            CVodeGetNumSteps(p->cvode, &nst);
            CVodeGetNumRhsEvals(p->cvode, &nfe);
            p->steps += nst - p->steps_seen;
            p->rhs_calls += nfe - p->rhs_seen;
            p->steps_seen = nst;
            p->rhs_seen = nfe;
        }
        state_event = flag > 0;
        if (flag == CV_ROOT_RETURN) CVodeGetRootInfo(p->cvode, p->roots);
        p->time = close_to(reached, target) ? target : reached;
        if (set_time(p, p->time)) return fmi2Error;
        if (p->spec.needs_completed) {
            if (completed_integrator_step(p, &step_event, &terminate)) return fmi2Error;
            if (terminate) {
                snprintf(p->message, sizeof p->message,
                         "the plant FMU asked to terminate at t = %.9g s", p->time);
                return fmi2Error;
            }
        }
        time_event = p->has_next_event && close_to(p->time, p->next_event);
        if (state_event || step_event || time_event) {
            if (enter_event_mode(p) || event_iteration(p) || get_indicators(p, p->z_before) ||
                reset(p))
                return fmi2Error;
        }
        if (++guard > 100000) {
            snprintf(p->message, sizeof p->message,
                     "more than 100000 events between t = %.9g s and %.9g s (chattering?)", t,
                     end);
            return fmi2Error;
        }
    }
    p->time = end;
    return set_time(p, end) ? fmi2Error : fmi2OK;
}

MTN_ME_EXPORT fmi2Status mtn_me_do_step(fmi2Component plant, fmi2Real t, fmi2Real h,
                                        fmi2Boolean no_set) {
    mtn_me_plant *p = (mtn_me_plant *)plant;
    (void)no_set;
    p->message[0] = '\0';
    return step(p, t, h);
}

MTN_ME_EXPORT const char *mtn_me_message(const mtn_me_plant *plant) { return plant->message; }

MTN_ME_EXPORT double mtn_me_time(const mtn_me_plant *plant) { return plant->time; }

MTN_ME_EXPORT size_t mtn_me_events(const mtn_me_plant *plant, double *times, size_t cap) {
    size_t i;
    for (i = 0; i < cap && i < plant->events; i++) times[i] = plant->event_times[i];
    return plant->events;
}

MTN_ME_EXPORT void mtn_me_counts(const mtn_me_plant *plant, long *steps, long *rhs_calls) {
    *steps = plant->steps;
    *rhs_calls = plant->rhs_calls;
}

MTN_ME_EXPORT int mtn_me_next_event(const mtn_me_plant *plant, double *time) {
    *time = plant->next_event;
    return plant->has_next_event;
}

MTN_ME_EXPORT void mtn_me_free(mtn_me_plant *plant) {
    if (plant == NULL) return;
    if (plant->cvode != NULL) CVodeFree(&plant->cvode);
    if (plant->LS != NULL) SUNLinSolFree(plant->LS);
    if (plant->A != NULL) SUNMatDestroy(plant->A);
    if (plant->x != NULL) N_VDestroy(plant->x);
    if (plant->abstol != NULL) N_VDestroy(plant->abstol);
    if (plant->ctx != NULL) SUNContext_Free(&plant->ctx);
    free(plant->z);
    free(plant->z_before);
    free(plant->roots);
    free(plant->event_times);
    free(plant);
}
