/*
 * StopMass3: the StopMass test plant (tests/fmus/stop_mass, FMI 2.0) as an FMI 3.0 FMU with
 * both interfaces, Model Exchange and Co-Simulation, of one model: a mass on a spring, driven
 * through an actuator lag, against a hard stop. Written by hand against the FMI 3.0 headers
 * FMPy ships (fmpy/c-code/fmi3Functions.h), in the style of the Modelica Reference-FMUs; the
 * physics is stop_mass/model.c's, the same arithmetic:
 *
 *   free:     dx/dt = v,  dv/dt = (f - k x - c v) / m,  df/dt = (u - f) / tau
 *   contact:  dx/dt = 0,  dv/dt = 0,                    df/dt = (u - f) / tau
 *
 * Event indicator z (valueReference 102): free, z = x_stop - x (the mass reaches the stop);
 * contact, z = f - k x_stop (the net force stops pressing the mass against the stop). At the
 * stop a mass faster than v_stick bounces (v := -e v), a slower one sticks (contact); it
 * leaves the stop when z < 0. Model Exchange: the importer integrates (CVODE), the event is
 * handled in fmi3UpdateDiscreteStates. Co-Simulation (without event mode or early return):
 * classical RK4 on sub-steps of at most min(1e-4, tau / 4) s, the stop located by bisection
 * to 1e-13 s. Functions of neither interface log that they are not supported and return
 * fmi3Error.
 *
 * Input u (N, held over each step); outputs x (m), v (m/s), f (N), contact (0 or 1).
 * Plain C99 and libm (see tests/fmus/build_stop_mass.py).
 */

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define INSTANTIATION_TOKEN "{5b2f7c90-3e1d-4a8b-9f64-0d7e2c1a9b35}"
#define MAX_SUBSTEP 1e-4

enum { VR_TIME, VR_U, VR_X, VR_V, VR_F, VR_CONTACT, VR_M, VR_K, VR_C, VR_TAU, VR_X_STOP,
       VR_E, VR_V_STICK, VR_X0, N_VR };
#define VR_DER_V 100
#define VR_DER_F 101
#define VR_Z 102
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
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
    int logging;
    int modelExchange;
    Mode mode;
    double time, u;
    double p[N_PARAMETERS];
    double s[3]; /* x, v, f */
    int contact;
} Instance;

#define P(i, name) ((i)->p[VR_##name - FIRST_PARAMETER])

/* -- the physics, shared by both interfaces (stop_mass/model.c's) ---------------------- */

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

/* -- logging --------------------------------------------------------------------------- */

static void logMessage(Instance *m, fmi3Status status, const char *category,
                       const char *format, ...) {
    char buffer[1024];
    va_list args;
    if (m == NULL || m->log == NULL) return;
    if (status == fmi3OK && !m->logging) return; /* errors always */
    va_start(args, format);
    vsnprintf(buffer, sizeof(buffer), format, args);
    va_end(args);
    m->log(m->environment, status, category, buffer);
}

static fmi3Status unsupported(fmi3Instance instance, const char *function) {
    logMessage((Instance *)instance, fmi3Error, "logStatusError", "%s is not supported.",
               function);
    return fmi3Error;
}

static fmi3Status fail(Instance *m, const char *function, const char *problem) {
    logMessage(m, fmi3Error, "logStatusError", "%s: %s.", function, problem);
    return fmi3Error;
}

#define INSTANCE Instance *m = (Instance *)instance; if (m == NULL) return fmi3Error

static void setDefaults(Instance *m) {
    int i;
    for (i = 0; i < N_PARAMETERS; i++) m->p[i] = PARAMETER_DEFAULTS[i];
    m->time = m->u = 0.0;
    m->s[0] = m->s[1] = m->s[2] = 0.0;
    m->contact = 0;
}

static Instance *instantiate(fmi3String instanceName, fmi3String instantiationToken,
                             fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                             fmi3LogMessageCallback log, int modelExchange) {
    Instance *m;
    if (instanceName == NULL || instantiationToken == NULL) return NULL;
    if (strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        if (log != NULL)
            log(environment, fmi3Error, "logStatusError", "wrong instantiation token");
        return NULL;
    }
    m = (Instance *)calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    m->name = (char *)malloc(strlen(instanceName) + 1);
    if (m->name == NULL) {
        free(m);
        return NULL;
    }
    strcpy(m->name, instanceName);
    m->environment = environment;
    m->log = log;
    m->logging = loggingOn ? 1 : 0;
    m->modelExchange = modelExchange;
    m->mode = Instantiated;
    setDefaults(m);
    return m;
}

/* -- common functions ------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE;
    (void)nCategories;
    (void)categories;
    m->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    if (eventModeUsed || earlyReturnAllowed) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "event mode and early return are not supported");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)instanceEnvironment, (void)logMessage, (void)clockUpdate;
    (void)lockPreemption, (void)unlockPreemption;
    return NULL; /* Model Exchange and Co-Simulation only */
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *m = (Instance *)instance;
    if (m == NULL) return;
    free(m->name);
    free(m);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE;
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (m->mode != Instantiated)
        return fail(m, "fmi3EnterInitializationMode", "not after instantiation");
    m->time = startTime;
    m->mode = InitializationMode;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    int i;
    INSTANCE;
    if (m->mode != InitializationMode)
        return fail(m, "fmi3ExitInitializationMode", "not in initialization mode");
    for (i = 0; i < N_PARAMETERS; i++) {
        const int positive = i != VR_X0 - FIRST_PARAMETER && i != VR_E - FIRST_PARAMETER;
        const int any = i == VR_X0 - FIRST_PARAMETER;
        if (!isfinite(m->p[i]) || (positive && m->p[i] <= 0.0) || (!any && m->p[i] < 0.0)) {
            logMessage(m, fmi3Error, "logStatusError",
                       "fmi3ExitInitializationMode: parameter %s must be finite and %s, got %g",
                       PARAMETER_NAMES[i], positive ? "> 0" : any ? "finite" : ">= 0", m->p[i]);
            m->mode = Failed;
            return fmi3Error;
        }
    }
    if (P(m, X0) > P(m, X_STOP)) {
        logMessage(m, fmi3Error, "logStatusError",
                   "fmi3ExitInitializationMode: x0 = %g is beyond the stop x_stop = %g",
                   P(m, X0), P(m, X_STOP));
        m->mode = Failed;
        return fmi3Error;
    }
    m->s[0] = P(m, X0);
    m->s[1] = 0.0;
    m->s[2] = 0.0;
    m->contact = 0;
    m->mode = m->modelExchange ? EventMode : StepMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE;
    m->mode = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE;
    setDefaults(m);
    m->mode = Instantiated;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    size_t i;
    INSTANCE;
    if (nValues != nValueReferences) return fail(m, "fmi3GetFloat64", "one value per reference");
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference vr = valueReferences[i];
        switch (vr) {
            case VR_TIME: values[i] = m->time; break;
            case VR_U: values[i] = m->u; break;
            case VR_X: values[i] = m->mode <= InitializationMode ? P(m, X0) : m->s[0]; break;
            case VR_V: values[i] = m->s[1]; break;
            case VR_F: values[i] = m->s[2]; break;
            case VR_CONTACT: values[i] = m->contact; break;
            case VR_Z: values[i] = indicator(m, m->s); break;
            case VR_DER_V:
            case VR_DER_F: {
                double ds[3];
                derivatives(m, m->s, ds);
                values[i] = ds[vr == VR_DER_V ? 1 : 2];
                break;
            }
            default:
                if (vr >= FIRST_PARAMETER && vr < N_VR) values[i] = m->p[vr - FIRST_PARAMETER];
                else return fail(m, "fmi3GetFloat64", "unknown value reference");
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    size_t i;
    INSTANCE;
    if (nValues != nValueReferences) return fail(m, "fmi3SetFloat64", "one value per reference");
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference vr = valueReferences[i];
        if (vr == VR_U) {
            if (!isfinite(values[i])) return fail(m, "fmi3SetFloat64", "input u must be finite");
            m->u = values[i];
        } else if (vr >= FIRST_PARAMETER && vr < N_VR) {
            if (m->mode > InitializationMode)
                return fail(m, "fmi3SetFloat64", "parameters are fixed after initialization");
            m->p[vr - FIRST_PARAMETER] = values[i];
        } else {
            return fail(m, "fmi3SetFloat64", "the value reference cannot be set");
        }
    }
    return fmi3OK;
}

/* -- Model Exchange -------------------------------------------------------------------- */

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE;
    if (!m->modelExchange) return unsupported(instance, "fmi3EnterEventMode");
    m->mode = EventMode;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                    fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    int changed;
    INSTANCE;
    if (m->mode != EventMode) return fail(m, "fmi3UpdateDiscreteStates", "not in event mode");
    changed = event(m);
    if (changed)
        logMessage(m, fmi3OK, "logEvents", "event at t = %.17g: contact = %d, v = %g", m->time,
                   m->contact, m->s[1]);
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE;
    if (m->mode != EventMode) return fail(m, "fmi3EnterContinuousTimeMode", "not in event mode");
    m->mode = ContinuousTimeMode;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    INSTANCE;
    m->time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    INSTANCE;
    if (nContinuousStates != 3)
        return fail(m, "fmi3SetContinuousStates", "there are 3 continuous states");
    memcpy(m->s, continuousStates, sizeof(m->s));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives_[],
                                             size_t nContinuousStates) {
    INSTANCE;
    if (nContinuousStates != 3)
        return fail(m, "fmi3GetContinuousStateDerivatives", "there are 3 continuous states");
    derivatives(m, m->s, derivatives_);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    INSTANCE;
    if (nEventIndicators != 1)
        return fail(m, "fmi3GetEventIndicators", "there is 1 event indicator");
    eventIndicators[0] = indicator(m, m->s);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    INSTANCE;
    if (nContinuousStates != 3)
        return fail(m, "fmi3GetContinuousStates", "there are 3 continuous states");
    memcpy(continuousStates, m->s, sizeof(m->s));
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    size_t i;
    INSTANCE;
    for (i = 0; i < nContinuousStates; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    INSTANCE;
    *nEventIndicators = 1;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    INSTANCE;
    *nContinuousStates = 3;
    return fmi3OK;
}

/* -- Co-Simulation --------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m->mode != StepMode) return fail(m, "fmi3DoStep", "not in step mode");
    if (!(isfinite(communicationStepSize) && communicationStepSize > 0.0 &&
          communicationStepSize <= 1e3))
        return fail(m, "fmi3DoStep", "bad step size");
    integrate(m, communicationStepSize);
    m->time = currentCommunicationPoint + communicationStepSize; /* never accumulated */
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = m->time;
    return fmi3OK;
}

/* -- not supported (generated from FMPy's fmi3FunctionTypes.h) ------------------------- */

fmi3Status fmi3GetFloat32(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Float32 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetFloat32");
}

fmi3Status fmi3GetInt8(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Int8 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetInt8");
}

fmi3Status fmi3GetUInt8(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3UInt8 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetUInt8");
}

fmi3Status fmi3GetInt16(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Int16 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetInt16");
}

fmi3Status fmi3GetUInt16(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3UInt16 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetUInt16");
}

fmi3Status fmi3GetInt32(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Int32 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetInt32");
}

fmi3Status fmi3GetUInt32(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3UInt32 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetUInt32");
}

fmi3Status fmi3GetInt64(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Int64 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetInt64");
}

fmi3Status fmi3GetUInt64(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3UInt64 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetUInt64");
}

fmi3Status fmi3GetBoolean(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Boolean values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetBoolean");
}

fmi3Status fmi3GetString(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3String values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetString");
}

fmi3Status fmi3GetBinary(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        size_t valueSizes[],
        fmi3Binary values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetBinary");
}

fmi3Status fmi3GetClock(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Clock values[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    return unsupported(instance, "fmi3GetClock");
}

fmi3Status fmi3SetFloat32(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Float32 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetFloat32");
}

fmi3Status fmi3SetInt8(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Int8 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetInt8");
}

fmi3Status fmi3SetUInt8(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3UInt8 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetUInt8");
}

fmi3Status fmi3SetInt16(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Int16 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetInt16");
}

fmi3Status fmi3SetUInt16(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3UInt16 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetUInt16");
}

fmi3Status fmi3SetInt32(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Int32 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetInt32");
}

fmi3Status fmi3SetUInt32(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3UInt32 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetUInt32");
}

fmi3Status fmi3SetInt64(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Int64 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetInt64");
}

fmi3Status fmi3SetUInt64(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3UInt64 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetUInt64");
}

fmi3Status fmi3SetBoolean(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Boolean values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetBoolean");
}

fmi3Status fmi3SetString(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3String values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetString");
}

fmi3Status fmi3SetBinary(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const size_t valueSizes[],
        const fmi3Binary values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3SetBinary");
}

fmi3Status fmi3SetClock(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Clock values[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)values;
    return unsupported(instance, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(
        fmi3Instance instance,
        fmi3ValueReference valueReference,
        size_t* nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(
        fmi3Instance instance,
        fmi3ValueReference dependent,
        size_t elementIndicesOfDependent[],
        fmi3ValueReference independents[],
        size_t elementIndicesOfIndependents[],
        fmi3DependencyKind dependencyKinds[],
        size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(
        fmi3Instance instance,
        fmi3FMUState* FMUState) {
    (void)FMUState;
    return unsupported(instance, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(
        fmi3Instance instance,
        fmi3FMUState FMUState) {
    (void)FMUState;
    return unsupported(instance, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(
        fmi3Instance instance,
        fmi3FMUState* FMUState) {
    (void)FMUState;
    return unsupported(instance, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(
        fmi3Instance instance,
        fmi3FMUState FMUState,
        size_t* size) {
    (void)FMUState;
    (void)size;
    return unsupported(instance, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(
        fmi3Instance instance,
        fmi3FMUState FMUState,
        fmi3Byte serializedState[],
        size_t size) {
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return unsupported(instance, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(
        fmi3Instance instance,
        const fmi3Byte serializedState[],
        size_t size,
        fmi3FMUState* FMUState) {
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return unsupported(instance, "fmi3DeserializeFMUState");
}

fmi3Status fmi3GetDirectionalDerivative(
        fmi3Instance instance,
        const fmi3ValueReference unknowns[],
        size_t nUnknowns,
        const fmi3ValueReference knowns[],
        size_t nKnowns,
        const fmi3Float64 seed[],
        size_t nSeed,
        fmi3Float64 sensitivity[],
        size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(
        fmi3Instance instance,
        const fmi3ValueReference unknowns[],
        size_t nUnknowns,
        const fmi3ValueReference knowns[],
        size_t nKnowns,
        const fmi3Float64 seed[],
        size_t nSeed,
        fmi3Float64 sensitivity[],
        size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(
        fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(
        fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Float64 intervals[],
        fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3UInt64 counters[],
        fmi3UInt64 resolutions[],
        fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        fmi3UInt64 counters[],
        fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3UInt64 counters[],
        const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3UInt64 counters[],
        const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(
        fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3EnterStepMode(
        fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterStepMode");
}

fmi3Status fmi3GetOutputDerivatives(
        fmi3Instance instance,
        const fmi3ValueReference valueReferences[],
        size_t nValueReferences,
        const fmi3Int32 orders[],
        fmi3Float64 values[],
        size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3ActivateModelPartition(
        fmi3Instance instance,
        fmi3ValueReference clockReference,
        fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition");
}
