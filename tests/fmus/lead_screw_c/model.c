/*
 * LeadScrewC: a stage driven through a lead screw by a DC motor, an integrator with Coulomb
 * friction (a test fixture: tests/fmus/lead_screw_c), FMI 2.0 Co-Simulation written by hand.
 * x = [position (m), velocity (m/s), current (A)], the motor voltage u:
 *
 *   dx/dt = v
 *   dv/dt = (k_t i / ratio - b v - F_c tanh(v / v_c)) / m
 *   di/dt = (u - R i - k_t v / ratio) / L
 *
 * ratio = lead / (2 pi) [m/rad]. No end stops: the position drifts at any constant voltage
 * that overcomes the friction. RK4 on sub-steps of at most 10 us, the input held; no FMU
 * state; a non-finite input or result is refused with fmi2Discard.
 */

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_NAME "LeadScrewC"
#define MODEL_GUID "{5a3e9c20-1b7d-4f68-a2c4-9e0b7d6f1a35}"

/* largest internal RK4 sub-step [s] */
#define MAX_SUBSTEP 1e-5
#define N_STATES 3
#define INPUT_NAME "voltage"

/* ---------------------------------------------------------------------------------- */
/* value references (must match modelDescription.xml)                                 */
/* ---------------------------------------------------------------------------------- */

enum {
    VR_TIME = 0,
    VR_INPUT = 1,
    VR_X = 2, /* outputs: the states, in order */
    VR_P0 = 5, /* physical parameters, in the order of PHYS_NAMES */
    VR_PN = 12,
    VR_X0 = 13, /* initial states */
    VR_XN0 = 15,
    N_VR = 16
};

#define N_PHYS (VR_PN - VR_P0 + 1)
static const char *const PHYS_NAMES[N_PHYS] = {"mass", "ratio", "k_t", "R", "L", "b", "F_c", "v_c"};
static const double PHYS_DEFAULTS[N_PHYS] = {5.0, 7.957747e-4, 0.1, 1.0, 1e-3, 50.0, 20.0, 1e-3};
/* 1: the parameter must be > 0; 0: any finite value */
static const int PHYS_POSITIVE[N_PHYS] = {1, 1, 1, 1, 1, 1, 1, 1};
static const char *const STATE_NAMES[N_STATES] = {"position", "velocity", "current"};
static const double STATE_DEFAULTS[N_STATES] = {0.0, 0.0, 0.0};

typedef enum {
    ModelInstantiated = 1 << 0,
    ModelInitializationMode = 1 << 1,
    ModelStepMode = 1 << 2,
    ModelTerminated = 1 << 3,
    ModelError = 1 << 4
} ModelState;

/* log categories, as bits */
enum {
    LOG_EVENTS = 1 << 0,
    LOG_WARNING = 1 << 1,
    LOG_DISCARD = 1 << 2,
    LOG_ERROR = 1 << 3,
    LOG_FATAL = 1 << 4,
    LOG_ALL = LOG_EVENTS | LOG_WARNING | LOG_DISCARD | LOG_ERROR | LOG_FATAL
};
#define N_LOG_CATEGORIES 5
static const char *const LOG_NAMES[N_LOG_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal"};

/* ---------------------------------------------------------------------------------- */
/* physics                                                                            */
/* ---------------------------------------------------------------------------------- */

/* the parameters in the order of PHYS_NAMES */
typedef struct {
    double mass, ratio, k_t, R, L, b, F_c, v_c;
} Lumped;

static Lumped lumpedConstants(const double p[N_PHYS]) {
    Lumped c;
    c.mass = p[0];
    c.ratio = p[1];
    c.k_t = p[2];
    c.R = p[3];
    c.L = p[4];
    c.b = p[5];
    c.F_c = p[6];
    c.v_c = p[7];
    return c;
}

/* the right-hand side of the model; x = [position, velocity, current] */
static void derivatives(const Lumped *c, const double x[N_STATES], double u,
                        double dx[N_STATES]) {
    const double force = c->k_t * x[2] / c->ratio;
    dx[0] = x[1];
    dx[1] = (force - c->b * x[1] - c->F_c * tanh(x[1] / c->v_c)) / c->mass;
    dx[2] = (u - c->R * x[2] - c->k_t * x[1] / c->ratio) / c->L;
}

typedef struct {
    /* bookkeeping */
    char *instanceName;
    fmi2CallbackFunctions functions; /* copied: the host's struct need not outlive us */
    ModelState state;
    unsigned logMask;

    /* variables */
    double time;
    double input;
    double phys[N_PHYS];
    double x0[N_STATES];
    double x[N_STATES];
    Lumped lumped;
} ModelInstance;

/* one classical RK4 step of size dt with the input held */
static void rk4(const Lumped *c, double x[N_STATES], double u, double dt) {
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], xt[N_STATES];
    int i;
    derivatives(c, x, u, k1);
    for (i = 0; i < N_STATES; i++) xt[i] = x[i] + 0.5 * dt * k1[i];
    derivatives(c, xt, u, k2);
    for (i = 0; i < N_STATES; i++) xt[i] = x[i] + 0.5 * dt * k2[i];
    derivatives(c, xt, u, k3);
    for (i = 0; i < N_STATES; i++) xt[i] = x[i] + dt * k3[i];
    derivatives(c, xt, u, k4);
    for (i = 0; i < N_STATES; i++)
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* ---------------------------------------------------------------------------------- */
/* logging and state checks                                                           */
/* ---------------------------------------------------------------------------------- */

/* The FMI logger is printf-like: escape '%' so that a pre-formatted message is safe. */
static void escapePercent(const char *in, char *out, size_t size) {
    size_t j = 0;
    for (; *in != '\0' && j + 2 < size; in++) {
        if (*in == '%') out[j++] = '%';
        out[j++] = *in;
    }
    out[j] = '\0';
}

static void logMessage(ModelInstance *comp, fmi2Status status, unsigned category,
                       const char *format, ...) {
    char buffer[1024], escaped[2048];
    const char *name = LOG_NAMES[0];
    va_list args;
    int i;
    if (!(comp->logMask & category) || comp->functions.logger == NULL) return;
    for (i = 0; i < N_LOG_CATEGORIES; i++) {
        if (category == (1u << i)) name = LOG_NAMES[i];
    }
    va_start(args, format);
    vsnprintf(buffer, sizeof(buffer), format, args);
    va_end(args);
    escapePercent(buffer, escaped, sizeof(escaped));
    comp->functions.logger(comp->functions.componentEnvironment, comp->instanceName, status,
                           name, escaped);
}

#define logError(comp, ...) logMessage((comp), fmi2Error, LOG_ERROR, __VA_ARGS__)
#define logDiscard(comp, ...) logMessage((comp), fmi2Discard, LOG_DISCARD, __VA_ARGS__)
#define logEvent(comp, ...) logMessage((comp), fmi2OK, LOG_EVENTS, __VA_ARGS__)

static const char *stateName(ModelState s) {
    switch (s) {
        case ModelInstantiated: return "Instantiated";
        case ModelInitializationMode: return "InitializationMode";
        case ModelStepMode: return "StepMode";
        case ModelTerminated: return "Terminated";
        case ModelError: return "Error";
    }
    return "unknown";
}

static int allowed(ModelInstance *comp, const char *function, int states) {
    if (comp->state & states) return 1;
    logError(comp, "%s: not allowed in state %s.", function, stateName(comp->state));
    return 0;
}

static fmi2Status unsupported(fmi2Component c, const char *function, const char *reason) {
    if (c != NULL) logError((ModelInstance *)c, "%s is not supported: %s.", function, reason);
    return fmi2Error;
}

#define BEFORE_STEP (ModelInstantiated | ModelInitializationMode)

static void setDefaults(ModelInstance *comp) {
    int i;
    comp->time = 0.0;
    comp->input = 0.0;
    for (i = 0; i < N_PHYS; i++) comp->phys[i] = PHYS_DEFAULTS[i];
    for (i = 0; i < N_STATES; i++) {
        comp->x0[i] = STATE_DEFAULTS[i];
        comp->x[i] = STATE_DEFAULTS[i];
    }
    comp->lumped = lumpedConstants(comp->phys);
    comp->state = ModelInstantiated;
}

/* ---------------------------------------------------------------------------------- */
/* common functions                                                                   */
/* ---------------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ModelInstance *comp = (ModelInstance *)c;
    size_t i;
    int j;
    if (comp == NULL) return fmi2Error;
    if (nCategories == 0) {
        comp->logMask = loggingOn ? LOG_ALL : 0u;
        return fmi2OK;
    }
    if (categories == NULL) {
        logError(comp, "fmi2SetDebugLogging: categories must not be NULL.");
        return fmi2Error;
    }
    for (i = 0; i < nCategories; i++) {
        unsigned bits = 0;
        if (categories[i] == NULL) {
            logError(comp, "fmi2SetDebugLogging: category %u is NULL.", (unsigned)i);
            return fmi2Error;
        }
        if (strcmp(categories[i], "logAll") == 0) bits = LOG_ALL;
        for (j = 0; j < N_LOG_CATEGORIES; j++) {
            if (strcmp(categories[i], LOG_NAMES[j]) == 0) bits = 1u << j;
        }
        if (bits == 0) {
            logError(comp, "fmi2SetDebugLogging: unknown log category \"%s\".", categories[i]);
            return fmi2Error;
        }
        comp->logMask = loggingOn ? (comp->logMask | bits) : (comp->logMask & ~bits);
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    ModelInstance *comp;
    size_t len;
    (void)fmuResourceLocation;
    (void)visible;

    if (functions == NULL || functions->logger == NULL) return NULL;
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError",
                          "fmi2Instantiate: allocateMemory and freeMemory are required.");
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError",
                          "fmi2Instantiate: missing instance name.");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError",
                          "fmi2Instantiate: " MODEL_NAME " supports Co-Simulation only.");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError",
                          "fmi2Instantiate: wrong GUID, expected " MODEL_GUID ".");
        return NULL;
    }

    comp = (ModelInstance *)functions->allocateMemory(1, sizeof(ModelInstance));
    if (comp == NULL) return NULL;
    len = strlen(instanceName);
    comp->instanceName = (char *)functions->allocateMemory(len + 1, sizeof(char));
    if (comp->instanceName == NULL) {
        functions->freeMemory(comp);
        return NULL;
    }
    memcpy(comp->instanceName, instanceName, len + 1);
    comp->functions = *functions;
    /* warnings, discards and errors are reported unless switched off; events on request */
    comp->logMask = (LOG_ALL & ~(unsigned)LOG_EVENTS) | (loggingOn ? LOG_EVENTS : 0u);
    setDefaults(comp);
    logEvent(comp, "fmi2Instantiate: instance \"%s\" created.", comp->instanceName);
    return comp;
}

void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    fmi2CallbackFreeMemory freeMemory;
    if (comp == NULL) return;
    logEvent(comp, "fmi2FreeInstance");
    freeMemory = comp->functions.freeMemory;
    freeMemory(comp->instanceName);
    freeMemory(comp);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ModelInstance *comp = (ModelInstance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2SetupExperiment", ModelInstantiated)) return fmi2Error;
    if (!isfinite(startTime)) {
        logError(comp, "fmi2SetupExperiment: startTime must be finite, got %g.", startTime);
        return fmi2Error;
    }
    comp->time = startTime;
    logEvent(comp, "fmi2SetupExperiment: startTime = %.17g", startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2EnterInitializationMode", ModelInstantiated)) return fmi2Error;
    comp->state = ModelInitializationMode;
    logEvent(comp, "fmi2EnterInitializationMode");
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    int i;
    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2ExitInitializationMode", ModelInitializationMode))
        return fmi2Error;

    for (i = 0; i < N_PHYS; i++) {
        if (!(isfinite(comp->phys[i]) && (!PHYS_POSITIVE[i] || comp->phys[i] > 0.0))) {
            logError(comp,
                     "fmi2ExitInitializationMode: parameter %s must be finite%s, got %.17g.",
                     PHYS_NAMES[i], PHYS_POSITIVE[i] ? " and > 0" : "", comp->phys[i]);
            comp->state = ModelError;
            return fmi2Error;
        }
    }
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(comp->x0[i])) {
            logError(comp,
                     "fmi2ExitInitializationMode: parameter %s_0 must be finite, got %g.",
                     STATE_NAMES[i], comp->x0[i]);
            comp->state = ModelError;
            return fmi2Error;
        }
    }
    comp->lumped = lumpedConstants(comp->phys);
    for (i = 0; i < N_STATES; i++) comp->x[i] = comp->x0[i];
    comp->state = ModelStepMode;
    logEvent(comp, "fmi2ExitInitializationMode: B_3 = k_t/(ratio m L) = %g",
             comp->lumped.k_t / (comp->lumped.ratio * comp->lumped.mass * comp->lumped.L));
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2Terminate", ModelStepMode)) return fmi2Error;
    comp->state = ModelTerminated;
    logEvent(comp, "fmi2Terminate at t = %.17g", comp->time);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    if (comp == NULL) return fmi2Error;
    setDefaults(comp);
    logEvent(comp, "fmi2Reset");
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------- */
/* getters and setters                                                                */
/* ---------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    ModelInstance *comp = (ModelInstance *)c;
    int before;
    size_t i;
    if (comp == NULL) return fmi2Error;
    before = (comp->state & BEFORE_STEP) != 0; /* the outputs show the start values */
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        logError(comp, "fmi2GetReal: vr and value must not be NULL.");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r == VR_TIME) {
            value[i] = comp->time;
        } else if (r == VR_INPUT) {
            value[i] = comp->input;
        } else if (r >= VR_X && r < VR_X + N_STATES) {
            value[i] = before ? comp->x0[r - VR_X] : comp->x[r - VR_X];
        } else if (r >= VR_P0 && r <= VR_PN) {
            value[i] = comp->phys[r - VR_P0];
        } else if (r >= VR_X0 && r <= VR_XN0) {
            value[i] = comp->x0[r - VR_X0];
        } else {
            logError(comp, "fmi2GetReal: unknown value reference %u.", (unsigned)r);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    ModelInstance *comp = (ModelInstance *)c;
    size_t i;
    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2SetReal", BEFORE_STEP | ModelStepMode)) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        logError(comp, "fmi2SetReal: vr and value must not be NULL.");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r == VR_INPUT) {
            comp->input = value[i]; /* a non-finite value is refused by fmi2DoStep */
        } else if (r >= VR_P0 && r <= VR_XN0) {
            if (!(comp->state & BEFORE_STEP)) {
                logError(comp,
                         "fmi2SetReal: value reference %u is a fixed parameter and can only be "
                         "set before fmi2ExitInitializationMode.",
                         (unsigned)r);
                return fmi2Error;
            }
            if (r >= VR_X0) {
                comp->x0[r - VR_X0] = value[i];
            } else {
                comp->phys[r - VR_P0] = value[i];
            }
        } else if (r < N_VR) {
            logError(comp, "fmi2SetReal: variable with value reference %u cannot be set.",
                     (unsigned)r);
            return fmi2Error;
        } else {
            logError(comp, "fmi2SetReal: unknown value reference %u.", (unsigned)r);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

static fmi2Status noVariables(fmi2Component c, const char *function, size_t nvr) {
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    logError((ModelInstance *)c, "%s: the model has no variables of this type.", function);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return noVariables(c, "fmi2GetInteger", nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return noVariables(c, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return noVariables(c, "fmi2GetString", nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return noVariables(c, "fmi2SetInteger", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return noVariables(c, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return noVariables(c, "fmi2SetString", nvr);
}

/* ---------------------------------------------------------------------------------- */
/* FMU state and directional derivatives: not supported (see modelDescription.xml)    */
/* ---------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)FMUstate;
    return unsupported(c, "fmi2GetFMUstate", "canGetAndSetFMUstate is false");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    (void)FMUstate;
    return unsupported(c, "fmi2SetFMUstate", "canGetAndSetFMUstate is false");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)FMUstate;
    return unsupported(c, "fmi2FreeFMUstate", "canGetAndSetFMUstate is false");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize", "canSerializeFMUstate is false");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate", "canSerializeFMUstate is false");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return unsupported(c, "fmi2DeSerializeFMUstate", "canSerializeFMUstate is false");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative",
                       "providesDirectionalDerivative is false");
}

/* ---------------------------------------------------------------------------------- */
/* co-simulation functions                                                            */
/* ---------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives",
                       "canInterpolateInputs is false (inputs are held constant)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ModelInstance *comp = (ModelInstance *)c;
    const double t = currentCommunicationPoint, h = communicationStepSize;
    double x[N_STATES], ratio, dt;
    long n, k;
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;

    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2DoStep", ModelStepMode)) return fmi2Error;

    if (!isfinite(t) || fabs(t - comp->time) > 1e-9 * fmax(1.0, fabs(comp->time))) {
        logError(comp, "fmi2DoStep: expected currentCommunicationPoint = %.17g, got %.17g.",
                 comp->time, t);
        return fmi2Error;
    }
    if (!(isfinite(h) && h > 0.0)) {
        logError(comp, "fmi2DoStep: communicationStepSize must be finite and > 0, got %.17g.",
                 h);
        return fmi2Error;
    }
    ratio = h / MAX_SUBSTEP;
    if (ratio > 1e9) {
        logError(comp, "fmi2DoStep: communicationStepSize %.17g is too large (> 1e4 s).", h);
        return fmi2Error;
    }
    if (!isfinite(comp->input)) {
        logDiscard(comp,
                   "fmi2DoStep: input " INPUT_NAME " must be finite, got %g (at t = %.17g); the step "
                   "is refused, the state is kept.",
                   comp->input, t);
        return fmi2Discard;
    }

    /* n = ceil(h / MAX_SUBSTEP); the relative slack keeps 1e-3 / 1e-5 at exactly 100 */
    n = (long)ceil(ratio * (1.0 - 1e-12));
    if (n < 1) n = 1;
    dt = h / (double)n;
    for (i = 0; i < N_STATES; i++) x[i] = comp->x[i];
    for (k = 0; k < n; k++) rk4(&comp->lumped, x, comp->input, dt);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(x[i])) {
            logDiscard(comp,
                       "fmi2DoStep: %s became non-finite over [%.17g, %.17g] with " INPUT_NAME " %g; "
                       "the step is refused, the state is kept.",
                       STATE_NAMES[i], t, t + h, comp->input);
            return fmi2Discard;
        }
    }
    for (i = 0; i < N_STATES; i++) comp->x[i] = x[i];

    /* never accumulate: the time is the end of this communication interval */
    comp->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ModelInstance *comp = (ModelInstance *)c;
    if (comp == NULL) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = comp->time; /* after a discarded step: its start, nothing was done */
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is available");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus", "no integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c == NULL) return fmi2Error;
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* the plant never asks to terminate */
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetBooleanStatus", "only fmi2Terminated is available");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus", "no string status is defined");
}
