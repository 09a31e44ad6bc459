/*
 * StopMass: an FMI 2.0 FMU with both interfaces, Model Exchange and Co-Simulation, of one
 * model: a mass on a spring, driven through an actuator lag, against a hard stop. A test
 * fixture of the Model Exchange support (written by hand in the style of the Modelica
 * Reference-FMUs): the same equations are integrated by the importer (ME: CVODE) or by the
 * FMU itself (CS: classical RK4 on sub-steps with the stop located by bisection), so that
 * the two can be compared; it has a state event (the stop) and, with a small tau, is stiff.
 *
 *   free:     dx/dt = v,  dv/dt = (f - k x - c v) / m,  df/dt = (u - f) / tau
 *   contact:  dx/dt = 0,  dv/dt = 0,                    df/dt = (u - f) / tau
 *
 * Event indicator: free, z = x_stop - x (the mass reaches the stop); contact, z = f - k x_stop
 * (the net force stops pressing the mass against the stop). At the stop, a mass faster than
 * v_stick bounces (v := -e v), a slower one sticks (contact); it leaves the stop when z < 0.
 * Input u (N, held over each step); outputs x (m), v (m/s), f (N), contact (0 or 1).
 *
 * Plain C99 and libm: cc -std=c99 -O2 -shared -fPIC -I<fmpy>/c-code model.c -lm
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{0c5e1a52-7d43-4b1e-8f6a-93d2a1b7c4e8}"
#define MAX_SUBSTEP 1e-4

enum { VR_TIME, VR_U, VR_X, VR_V, VR_F, VR_CONTACT, VR_M, VR_K, VR_C, VR_TAU, VR_X_STOP,
       VR_E, VR_V_STICK, VR_X0, N_VR };
#define VR_DER_V 100
#define VR_DER_F 101
#define FIRST_PARAMETER VR_M
#define N_PARAMETERS (N_VR - FIRST_PARAMETER)
static const char *PARAMETER_NAMES[N_PARAMETERS] = {"m", "k", "c", "tau", "x_stop", "e",
                                                    "v_stick", "x0"};
static const double PARAMETER_DEFAULTS[N_PARAMETERS] = {1.0, 10.0, 1.0, 0.01, 0.1, 0.5,
                                                        1e-3, 0.0};

typedef enum { Instantiated, InitializationMode, EventMode, ContinuousTimeMode, StepMode,
               Terminated, Failed } Mode;

typedef struct {
    char *name;
    fmi2CallbackFunctions cb;
    fmi2Type type;
    Mode mode;
    fmi2Boolean logEvents;
    double time, u;
    double p[N_PARAMETERS];
    double s[3]; /* x, v, f */
    int contact;
} Instance;

#define P(i, name) ((i)->p[VR_##name - FIRST_PARAMETER])

/* ---------------------------------------------------------------------------------- */
/* the physics, shared by both interfaces                                             */
/* ---------------------------------------------------------------------------------- */

static void derivatives(const Instance *m, const double s[3], double ds[3]) {
    ds[2] = (m->u - s[2]) / P(m, TAU);
    if (m->contact) {
        ds[0] = ds[1] = 0.0;
    } else {
        ds[0] = s[1];
        ds[1] = (s[2] - P(m, K) * s[0] - P(m, C) * s[1]) / P(m, M);
    }
}

static double indicator(const Instance *m, const double s[3]) {
    return m->contact ? s[2] - P(m, K) * P(m, X_STOP) : P(m, X_STOP) - s[0];
}

/* the event at the stop or on leaving it; returns whether a discrete state changed */
static int event(Instance *m) {
    /* an importer's root finder stops within its tolerance of the stop, on either side */
    if (!m->contact && m->s[0] >= P(m, X_STOP) - 1e-9 * fmax(1.0, fabs(P(m, X_STOP))) &&
        m->s[1] > 0.0) {
        m->s[0] = P(m, X_STOP);
        if (m->s[1] > P(m, V_STICK)) {
            /* just off the stop: an indicator that starts at exactly 0 is taken by a root
               finder (CVODE) for an inactive root and its next crossing missed */
            m->s[0] -= 1e-10 * fmax(1.0, fabs(P(m, X_STOP)));
            m->s[1] = -P(m, E) * m->s[1];
        } else {
            m->s[1] = 0.0;
            m->contact = m->s[2] - P(m, K) * P(m, X_STOP) > 0.0;
        }
        return 1;
    }
    if (m->contact && indicator(m, m->s) <= 0.0) {
        m->contact = 0;
        return 1;
    }
    return 0;
}

static void rk4(const Instance *m, double s[3], double dt) {
    double k1[3], k2[3], k3[3], k4[3], t[3];
    int i;
    derivatives(m, s, k1);
    for (i = 0; i < 3; i++) t[i] = s[i] + 0.5 * dt * k1[i];
    derivatives(m, t, k2);
    for (i = 0; i < 3; i++) t[i] = s[i] + 0.5 * dt * k2[i];
    derivatives(m, t, k3);
    for (i = 0; i < 3; i++) t[i] = s[i] + dt * k3[i];
    derivatives(m, t, k4);
    for (i = 0; i < 3; i++) s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* CS: integrate over [t, t + h] with u held, the event located by bisection to 1e-13 s */
static void integrate(Instance *m, double h) {
    const double sub = fmin(MAX_SUBSTEP, P(m, TAU) / 4.0);
    const long n = (long)ceil(h / sub * (1.0 - 1e-12));
    const double dt = h / (double)(n < 1 ? 1 : n);
    long k;
    for (k = 0; k < (n < 1 ? 1 : n); k++) {
        double remaining = dt;
        int guard = 0;
        while (remaining > 0.0 && guard++ < 100) {
            double trial[3], lo = 0.0, hi = remaining;
            memcpy(trial, m->s, sizeof(trial));
            rk4(m, trial, remaining);
            if (indicator(m, m->s) > 0.0 && indicator(m, trial) <= 0.0) {
                while (hi - lo > 1e-13) { /* the first crossing within the sub-step */
                    const double mid = 0.5 * (lo + hi);
                    memcpy(trial, m->s, sizeof(trial));
                    rk4(m, trial, mid);
                    if (indicator(m, trial) <= 0.0) hi = mid;
                    else lo = mid;
                }
                rk4(m, m->s, hi);
                event(m);
                remaining -= hi;
            } else {
                memcpy(m->s, trial, sizeof(trial));
                remaining = 0.0;
            }
        }
    }
}

/* ---------------------------------------------------------------------------------- */
/* FMI plumbing                                                                       */
/* ---------------------------------------------------------------------------------- */

static void logf_(Instance *m, fmi2Status status, const char *fmt, ...) {
    char buffer[512];
    va_list args;
    if (status == fmi2OK && !m->logEvents) return;
    va_start(args, fmt);
    vsnprintf(buffer, sizeof(buffer), fmt, args);
    va_end(args);
    m->cb.logger(m->cb.componentEnvironment, m->name, status,
                 status == fmi2OK ? "logEvents" : "logStatusError", "%s", buffer);
}

static fmi2Status fail(Instance *m, const char *fmt, const char *what) {
    logf_(m, fmi2Error, fmt, what);
    return fmi2Error;
}

#define INSTANCE Instance *m = (Instance *)c; if (m == NULL) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    INSTANCE;
    (void)n;
    (void)cat;
    m->logEvents = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *m;
    int i;
    (void)resources;
    (void)visible;
    if (cb == NULL || cb->logger == NULL || cb->allocateMemory == NULL || name == NULL)
        return NULL;
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: wrong GUID");
        return NULL;
    }
    m = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (m == NULL) return NULL;
    m->name = (char *)cb->allocateMemory(strlen(name) + 1, 1);
    if (m->name == NULL) {
        cb->freeMemory(m);
        return NULL;
    }
    strcpy(m->name, name);
    m->cb = *cb;
    m->type = type;
    m->logEvents = loggingOn;
    m->mode = Instantiated;
    for (i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETER_DEFAULTS[i];
    m->time = m->u = 0.0;
    m->s[0] = m->s[1] = m->s[2] = 0.0;
    m->contact = 0;
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (m == NULL) return;
    m->cb.freeMemory(m->name);
    m->cb.freeMemory(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    INSTANCE;
    (void)tolDefined;
    (void)tol;
    (void)stopDefined;
    (void)stop;
    m->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE;
    if (m->mode != Instantiated) return fail(m, "%s: not after instantiation", "fmi2EnterInitializationMode");
    m->mode = InitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    int i;
    INSTANCE;
    if (m->mode != InitializationMode) return fail(m, "%s: not in initialization mode", "fmi2ExitInitializationMode");
    for (i = 0; i < N_PARAMETERS; i++) {
        const int positive = i != VR_X0 - FIRST_PARAMETER && i != VR_E - FIRST_PARAMETER;
        const int any = i == VR_X0 - FIRST_PARAMETER;
        if (!isfinite(m->p[i]) || (positive && m->p[i] <= 0.0) || (!any && m->p[i] < 0.0)) {
            logf_(m, fmi2Error, "fmi2ExitInitializationMode: parameter %s must be finite and %s, got %g",
                  PARAMETER_NAMES[i], positive ? "> 0" : any ? "finite" : ">= 0", m->p[i]);
            m->mode = Failed;
            return fmi2Error;
        }
    }
    if (P(m, X0) > P(m, X_STOP)) {
        logf_(m, fmi2Error, "fmi2ExitInitializationMode: x0 = %g is beyond the stop x_stop = %g",
              P(m, X0), P(m, X_STOP));
        m->mode = Failed;
        return fmi2Error;
    }
    m->s[0] = P(m, X0);
    m->s[1] = 0.0;
    m->s[2] = 0.0;
    m->contact = 0;
    m->mode = m->type == fmi2ModelExchange ? EventMode : StepMode;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE;
    m->mode = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    int i;
    INSTANCE;
    for (i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETER_DEFAULTS[i];
    m->time = m->u = 0.0;
    m->s[0] = m->s[1] = m->s[2] = 0.0;
    m->contact = 0;
    m->mode = Instantiated;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    size_t i;
    INSTANCE;
    for (i = 0; i < n; i++) {
        switch (vr[i]) {
            case VR_TIME: v[i] = m->time; break;
            case VR_U: v[i] = m->u; break;
            case VR_X: v[i] = m->mode <= InitializationMode ? P(m, X0) : m->s[0]; break;
            case VR_V: v[i] = m->s[1]; break;
            case VR_F: v[i] = m->s[2]; break;
            case VR_CONTACT: v[i] = m->contact; break;
            case VR_DER_V:
            case VR_DER_F: {
                double ds[3];
                derivatives(m, m->s, ds);
                v[i] = ds[vr[i] == VR_DER_V ? 1 : 2];
                break;
            }
            default:
                if (vr[i] >= FIRST_PARAMETER && vr[i] < N_VR) v[i] = m->p[vr[i] - FIRST_PARAMETER];
                else return fail(m, "%s: unknown value reference", "fmi2GetReal");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    size_t i;
    INSTANCE;
    for (i = 0; i < n; i++) {
        if (vr[i] == VR_U) {
            if (!isfinite(v[i])) return fail(m, "%s: input u must be finite", "fmi2SetReal");
            m->u = v[i];
        } else if (vr[i] >= FIRST_PARAMETER && vr[i] < N_VR) {
            if (m->mode > InitializationMode)
                return fail(m, "%s: parameters are fixed after initialization", "fmi2SetReal");
            m->p[vr[i] - FIRST_PARAMETER] = v[i];
        } else {
            return fail(m, "%s: the value reference cannot be set", "fmi2SetReal");
        }
    }
    return fmi2OK;
}

static fmi2Status none(fmi2Component c, size_t n, const char *what) {
    INSTANCE;
    return n == 0 ? fmi2OK : fail(m, "%s: no such variables", what);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v; return none(c, n, "fmi2GetInteger");
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v; return none(c, n, "fmi2GetBoolean");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v; return none(c, n, "fmi2GetString");
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v; return none(c, n, "fmi2SetInteger");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v; return none(c, n, "fmi2SetBoolean");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v; return none(c, n, "fmi2SetString");
}

#define UNSUPPORTED(name) { INSTANCE; return fail(m, "%s is not supported", name); }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED("fmi2GetFMUstate") }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; UNSUPPORTED("fmi2SetFMUstate") }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED("fmi2FreeFMUstate") }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n; UNSUPPORTED("fmi2SerializedFMUstateSize")
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n; UNSUPPORTED("fmi2SerializeFMUstate")
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n; UNSUPPORTED("fmi2DeSerializeFMUstate")
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk,
                                        const fmi2Real dk[], fmi2Real du[]) {
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    UNSUPPORTED("fmi2GetDirectionalDerivative")
}

/* ---------------------------------------------------------------------------------- */
/* Model Exchange                                                                     */
/* ---------------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    INSTANCE;
    m->mode = EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    INSTANCE;
    if (m->mode != EventMode) return fail(m, "%s: not in event mode", "fmi2NewDiscreteStates");
    info->valuesOfContinuousStatesChanged = event(m) ? fmi2True : fmi2False;
    if (info->valuesOfContinuousStatesChanged)
        logf_(m, fmi2OK, "event at t = %.17g: contact = %d, v = %g", m->time, m->contact, m->s[1]);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    INSTANCE;
    m->mode = ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    INSTANCE;
    (void)noSetPrior;
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    INSTANCE;
    m->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    INSTANCE;
    if (n != 3) return fail(m, "%s: there are 3 continuous states", "fmi2SetContinuousStates");
    memcpy(m->s, x, sizeof(m->s));
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    INSTANCE;
    if (n != 3) return fail(m, "%s: there are 3 continuous states", "fmi2GetDerivatives");
    derivatives(m, m->s, dx);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    INSTANCE;
    if (n != 1) return fail(m, "%s: there is 1 event indicator", "fmi2GetEventIndicators");
    z[0] = indicator(m, m->s);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    INSTANCE;
    if (n != 3) return fail(m, "%s: there are 3 continuous states", "fmi2GetContinuousStates");
    memcpy(x, m->s, sizeof(m->s));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    size_t i;
    INSTANCE;
    for (i = 0; i < n; i++) x[i] = 1.0;
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------- */
/* Co-Simulation                                                                      */
/* ---------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    UNSUPPORTED("fmi2SetRealInputDerivatives")
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    UNSUPPORTED("fmi2GetRealOutputDerivatives")
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    INSTANCE;
    (void)noSetPrior;
    if (m->mode != StepMode) return fail(m, "%s: not in step mode", "fmi2DoStep");
    if (!(isfinite(h) && h > 0.0 && h <= 1e3)) return fail(m, "%s: bad step size", "fmi2DoStep");
    integrate(m, h);
    m->time = t + h; /* from the master's time, never accumulated */
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) UNSUPPORTED("fmi2CancelStep")
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)s; (void)v; UNSUPPORTED("fmi2GetStatus")
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    INSTANCE;
    if (s != fmi2LastSuccessfulTime) return fail(m, "%s: only fmi2LastSuccessfulTime", "fmi2GetRealStatus");
    *v = m->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)s; (void)v; UNSUPPORTED("fmi2GetIntegerStatus")
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    INSTANCE;
    if (s != fmi2Terminated) return fail(m, "%s: only fmi2Terminated", "fmi2GetBooleanStatus");
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)s; (void)v; UNSUPPORTED("fmi2GetStringStatus")
}
