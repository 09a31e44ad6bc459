/*
 * FaultPlantC: the servo plant of ServoPlantC (tests/fmus/servo_plant_c) that fails on
 * purpose, a test fixture of the tools' fault handling. Two more parameters:
 *
 *   fault_mode  0 none, 1 fmi2DoStep returns fmi2Error, 2 the outputs become NaN,
 *               3 abort(), 4 a segmentation fault, 5 fmi2DoStep never returns (a hang)
 *   fault_time  the communication time from which the fault happens (s)
 *
 * The fault is taken in the first fmi2DoStep that starts at or after fault_time.
 */
/*
 * FaultPlantC: an FMI 2.0 Co-Simulation FMU of the servo-hydraulic actuator of
 * Sun et al. (2023), equation (53), written by hand in the style of the Modelica
 * Reference-FMUs. It is a test fixture for the co-simulation runner: a plant FMU that
 * is not produced by the project's own Python exporter.
 *
 *   dx1/dt = x2
 *   dx2/dt = -f11 x1 - f12 x2 + x3
 *   dx3/dt = -f21 x2 - f22 x3 + f23 u
 *
 *   f11 = k_s/m, f12 = c/m, f21 = 4 beta_e omega^2/(V_t m),
 *   f22 = 4 beta_e C_t/(V_t m), f23 = 4 beta_e omega chi/(V_t m)
 *
 * Input valve_cmd (u) is held constant over each fmi2DoStep (zero-order hold). The step
 * is integrated with the classical fourth-order Runge-Kutta method on n = ceil(h / 1e-5)
 * equal sub-steps, so the result depends on the communication step size only through
 * the hold. Outputs: piston_pos (x1), piston_vel (x2), force_term (x3).
 *
 * Plain C99, only libm. Build (see tests/fmus/build_c_plant.py):
 *   cc -std=c99 -O2 -shared -fPIC -Wall -Wextra -Werror -I<fmpy>/c-code model.c -lm
 */

#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{7f3c2a10-5b6e-4d1a-9c8f-2e4b6d8a0c15}"

/* largest internal RK4 sub-step [s] */
#define MAX_SUBSTEP 1e-5

/* ---------------------------------------------------------------------------------- */
/* value references (must match modelDescription.xml)                                 */
/* ---------------------------------------------------------------------------------- */

enum {
    VR_TIME = 0,
    VR_VALVE_CMD = 1,
    VR_PISTON_POS = 2,
    VR_PISTON_VEL = 3,
    VR_FORCE_TERM = 4,
    VR_M = 5,
    VR_K_S = 6,
    VR_C = 7,
    VR_V_T = 8,
    VR_BETA_E = 9,
    VR_OMEGA = 10,
    VR_C_T = 11,
    VR_CHI = 12,
    VR_X1_0 = 13,
    VR_X2_0 = 14,
    VR_X3_0 = 15,
    VR_FAULT_MODE = 16,
    VR_FAULT_TIME = 17,
    N_VR = 18
};

/* physical parameters, indexed by vr - VR_M */
#define N_PHYS 8
static const char *const PHYS_NAMES[N_PHYS] = {"m", "k_s", "c", "V_t",
                                               "beta_e", "omega", "C_t", "chi"};
static const double PHYS_DEFAULTS[N_PHYS] = {38.0,  1.425e4, 1.425e3, 5.6e-5,
                                             600e6, 2.8e-4,  4e-13,   1e-2};

typedef enum {
    ModelInstantiated = 1 << 0,
    ModelInitializationMode = 1 << 1,
    ModelStepMode = 1 << 2,
    ModelTerminated = 1 << 3,
    ModelError = 1 << 4
} ModelState;

typedef struct {
    double f11, f12, f21, f22, f23;
} Coefficients;

typedef struct {
    /* bookkeeping */
    char *instanceName;
    fmi2CallbackFunctions functions; /* copied: the host's struct need not outlive us */
    ModelState state;
    fmi2Boolean logEvents;
    fmi2Boolean logStatusError;

    /* variables */
    double time;
    double valve_cmd;
    double phys[N_PHYS];
    double x0[3];
    double x[3];
    double fault_mode;
    double fault_time;
    Coefficients f;
} ModelInstance;

/* ---------------------------------------------------------------------------------- */
/* physics                                                                            */
/* ---------------------------------------------------------------------------------- */

static Coefficients coefficients(const double p[N_PHYS]) {
    const double m = p[0], k_s = p[1], c = p[2], V_t = p[3];
    const double beta_e = p[4], omega = p[5], C_t = p[6], chi = p[7];
    Coefficients f;
    f.f11 = k_s / m;
    f.f12 = c / m;
    f.f21 = 4.0 * beta_e * omega * omega / (V_t * m);
    f.f22 = 4.0 * beta_e * C_t / (V_t * m);
    f.f23 = 4.0 * beta_e * omega * chi / (V_t * m);
    return f;
}

/* the right-hand side of equation (53) */
static void derivatives(const Coefficients *f, const double x[3], double u, double dx[3]) {
    dx[0] = x[1];
    dx[1] = -f->f11 * x[0] - f->f12 * x[1] + x[2];
    dx[2] = -f->f21 * x[1] - f->f22 * x[2] + f->f23 * u;
}

/* one classical RK4 step of size dt with u held */
static void rk4(const Coefficients *f, double x[3], double u, double dt) {
    double k1[3], k2[3], k3[3], k4[3], xt[3];
    int i;
    derivatives(f, x, u, k1);
    for (i = 0; i < 3; i++) xt[i] = x[i] + 0.5 * dt * k1[i];
    derivatives(f, xt, u, k2);
    for (i = 0; i < 3; i++) xt[i] = x[i] + 0.5 * dt * k2[i];
    derivatives(f, xt, u, k3);
    for (i = 0; i < 3; i++) xt[i] = x[i] + dt * k3[i];
    derivatives(f, xt, u, k4);
    for (i = 0; i < 3; i++) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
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

static void logMessage(ModelInstance *comp, fmi2Status status, fmi2String category,
                       const char *format, ...) {
    char buffer[1024], escaped[2048];
    va_list args;
    fmi2Boolean enabled = (strcmp(category, "logStatusError") == 0) ? comp->logStatusError
                                                                     : comp->logEvents;
    if (!enabled || comp->functions.logger == NULL) return;
    va_start(args, format);
    vsnprintf(buffer, sizeof(buffer), format, args);
    va_end(args);
    escapePercent(buffer, escaped, sizeof(escaped));
    comp->functions.logger(comp->functions.componentEnvironment, comp->instanceName, status,
                           category, escaped);
}

#define logError(comp, ...) logMessage((comp), fmi2Error, "logStatusError", __VA_ARGS__)
#define logEvent(comp, ...) logMessage((comp), fmi2OK, "logEvents", __VA_ARGS__)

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

#define ANY_STATE \
    (ModelInstantiated | ModelInitializationMode | ModelStepMode | ModelTerminated | ModelError)
#define BEFORE_STEP (ModelInstantiated | ModelInitializationMode)

static void setDefaults(ModelInstance *comp) {
    int i;
    comp->time = 0.0;
    comp->valve_cmd = 0.0;
    for (i = 0; i < N_PHYS; i++) comp->phys[i] = PHYS_DEFAULTS[i];
    for (i = 0; i < 3; i++) {
        comp->x0[i] = 0.0;
        comp->x[i] = 0.0;
    }
    comp->fault_mode = 0.0;
    comp->fault_time = 0.0;
    comp->f = coefficients(comp->phys);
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
    if (comp == NULL) return fmi2Error;
    if (nCategories == 0) {
        comp->logEvents = loggingOn;
        comp->logStatusError = loggingOn;
        return fmi2OK;
    }
    if (categories == NULL) {
        logError(comp, "fmi2SetDebugLogging: categories must not be NULL.");
        return fmi2Error;
    }
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories[i];
        if (cat == NULL) {
            logError(comp, "fmi2SetDebugLogging: category %u is NULL.", (unsigned)i);
            return fmi2Error;
        } else if (strcmp(cat, "logEvents") == 0) {
            comp->logEvents = loggingOn;
        } else if (strcmp(cat, "logStatusError") == 0) {
            comp->logStatusError = loggingOn;
        } else if (strcmp(cat, "logAll") == 0) {
            comp->logEvents = loggingOn;
            comp->logStatusError = loggingOn;
        } else {
            logError(comp, "fmi2SetDebugLogging: unknown log category \"%s\".", cat);
            return fmi2Error;
        }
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
                          "fmi2Instantiate: FaultPlantC supports Co-Simulation only.");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "fmi2Instantiate: wrong GUID, expected "
                          MODEL_GUID ".");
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
    comp->logEvents = loggingOn;
    comp->logStatusError = fmi2True; /* errors are reported unless switched off */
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
        if (!(isfinite(comp->phys[i]) && comp->phys[i] > 0.0)) {
            logError(comp,
                     "fmi2ExitInitializationMode: parameter %s must be finite and > 0, "
                     "got %.17g.",
                     PHYS_NAMES[i], comp->phys[i]);
            comp->state = ModelError;
            return fmi2Error;
        }
    }
    for (i = 0; i < 3; i++) {
        if (!isfinite(comp->x0[i])) {
            logError(comp, "fmi2ExitInitializationMode: parameter x%d_0 must be finite, got %g.",
                     i + 1, comp->x0[i]);
            comp->state = ModelError;
            return fmi2Error;
        }
    }
    comp->f = coefficients(comp->phys);
    if (!(isfinite(comp->f.f11) && isfinite(comp->f.f12) && isfinite(comp->f.f21) &&
          isfinite(comp->f.f22) && isfinite(comp->f.f23))) {
        logError(comp,
                 "fmi2ExitInitializationMode: the parameters give non-finite coefficients "
                 "(f11=%g, f12=%g, f21=%g, f22=%g, f23=%g).",
                 comp->f.f11, comp->f.f12, comp->f.f21, comp->f.f22, comp->f.f23);
        comp->state = ModelError;
        return fmi2Error;
    }
    for (i = 0; i < 3; i++) comp->x[i] = comp->x0[i];
    comp->state = ModelStepMode;
    logEvent(comp, "fmi2ExitInitializationMode: f11=%g f12=%g f21=%g f22=%g f23=%g",
             comp->f.f11, comp->f.f12, comp->f.f21, comp->f.f22, comp->f.f23);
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
    const int before = (comp != NULL) && (comp->state & BEFORE_STEP);
    size_t i;
    if (comp == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        logError(comp, "fmi2GetReal: vr and value must not be NULL.");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        switch (r) {
            case VR_TIME: value[i] = comp->time; break;
            case VR_VALVE_CMD: value[i] = comp->valve_cmd; break;
            case VR_PISTON_POS: value[i] = before ? comp->x0[0] : comp->x[0]; break;
            case VR_PISTON_VEL: value[i] = before ? comp->x0[1] : comp->x[1]; break;
            case VR_FORCE_TERM: value[i] = before ? comp->x0[2] : comp->x[2]; break;
            case VR_X1_0:
            case VR_X2_0:
            case VR_X3_0: value[i] = comp->x0[r - VR_X1_0]; break;
            case VR_FAULT_MODE: value[i] = comp->fault_mode; break;
            case VR_FAULT_TIME: value[i] = comp->fault_time; break;
            default:
                if (r >= VR_M && r < VR_M + N_PHYS) {
                    value[i] = comp->phys[r - VR_M];
                } else {
                    logError(comp, "fmi2GetReal: unknown value reference %u.", (unsigned)r);
                    return fmi2Error;
                }
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    ModelInstance *comp = (ModelInstance *)c;
    size_t i;
    if (comp == NULL) return fmi2Error;
    if (!allowed(comp, "fmi2SetReal", ModelInstantiated | ModelInitializationMode | ModelStepMode))
        return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        logError(comp, "fmi2SetReal: vr and value must not be NULL.");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r == VR_VALVE_CMD) {
            comp->valve_cmd = value[i]; /* a non-finite value is rejected by fmi2DoStep */
        } else if (r == VR_FAULT_MODE || r == VR_FAULT_TIME) {
            if (!(comp->state & BEFORE_STEP)) {
                logError(comp, "fmi2SetReal: the fault parameters are fixed.");
                return fmi2Error;
            }
            if (r == VR_FAULT_MODE) comp->fault_mode = value[i];
            else comp->fault_time = value[i];
        } else if (r >= VR_M && r <= VR_X3_0) {
            if (!(comp->state & BEFORE_STEP)) {
                logError(comp,
                         "fmi2SetReal: value reference %u is a fixed parameter and can only be "
                         "set before fmi2ExitInitializationMode.",
                         (unsigned)r);
                return fmi2Error;
            }
            if (r >= VR_X1_0) {
                comp->x0[r - VR_X1_0] = value[i];
            } else {
                comp->phys[r - VR_M] = value[i];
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

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate", "canSerializeFMUstate is false");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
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
    double ratio, dt;
    long n, k;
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
    if (!isfinite(comp->valve_cmd)) {
        logError(comp, "fmi2DoStep: input valve_cmd must be finite, got %g (at t = %.17g).",
                 comp->valve_cmd, t);
        comp->state = ModelError;
        return fmi2Error;
    }

    if (comp->fault_mode != 0.0 && t >= comp->fault_time) {
        const int mode = (int)comp->fault_mode;
        if (mode != 2 || !isnan(comp->x[0]))
            logError(comp, "fmi2DoStep: fault mode %d at t = %.17g (fault injection).", mode, t);
        if (mode == 1) {
            comp->state = ModelError;
            return fmi2Error;
        }
        if (mode == 2) {
            comp->x[0] = comp->x[1] = comp->x[2] = NAN;
            comp->time = t + h;
            return fmi2OK;
        }
        if (mode == 3) abort();
        if (mode == 4) raise(SIGSEGV);
        if (mode == 5) {
            volatile int forever = 1;
            while (forever) {
            }
        }
    }

    /* n = ceil(h / 1e-5); the relative slack keeps 1e-4 / 1e-5 = 10.000000000000002 at 10 */
    n = (long)ceil(ratio * (1.0 - 1e-12));
    if (n < 1) n = 1;
    dt = h / (double)n;
    for (k = 0; k < n; k++) rk4(&comp->f, comp->x, comp->valve_cmd, dt);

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
        *value = comp->time;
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
