/*
 * ServoPlantC3: an FMI 3.0 Co-Simulation FMU of the servo-hydraulic actuator of
 * Sun et al. (2023), equation (53), written by hand in the style of the Modelica
 * Reference-FMUs (FMI 3.0). A test fixture for the co-simulation runner: an FMI 3.0 plant
 * that is not produced by the project's own build (tests/test_native_loop.py).
 *
 * The physics is tests/fmus/servo_plant_c/model.c's (ServoPlantC, FMI 2.0), the same
 * arithmetic: valve_cmd (u) held over each fmi3DoStep, classical RK4 on
 * n = ceil(h / 1e-5) equal sub-steps; outputs piston_pos (x1), piston_vel (x2),
 * force_term (x3). One addition: the parameter stop_position; once |piston_pos| exceeds
 * it after a step, fmi3DoStep returns fmi3OK with terminateSimulation = true (an FMU that
 * asks its importer to end the run). A non-finite valve_cmd makes fmi3DoStep return
 * fmi3Discard (the state is kept).
 *
 * Only Co-Simulation without event mode or early return is provided; every other FMI 3.0
 * function logs that it is not supported and returns fmi3Error.
 *
 * Plain C99, only libm. Build (see tests/fmus/build_c_plant.py): the flags of the
 * native FMUs, against the FMI 3.0 headers FMPy ships.
 */

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define INSTANTIATION_TOKEN "{8d0a6c2e-41f7-4b59-9c3e-7f2a5b1d6e04}"

/* largest internal RK4 sub-step [s] */
#define MAX_SUBSTEP 1e-5

/* value references (must match modelDescription.xml) */
enum {
    VR_TIME = 0,
    VR_VALVE_CMD = 1,
    VR_PISTON_POS = 2,
    VR_PISTON_VEL = 3,
    VR_FORCE_TERM = 4,
    VR_M = 5, /* .. VR_CHI = 12: the physical parameters */
    VR_X1_0 = 13,
    VR_X3_0 = 15,
    VR_STOP_POSITION = 16,
    N_VR = 17
};

#define N_PHYS 8
static const char *const PHYS_NAMES[N_PHYS] = {"m", "k_s", "c", "V_t",
                                               "beta_e", "omega", "C_t", "chi"};
static const double PHYS_DEFAULTS[N_PHYS] = {38.0,  1.425e4, 1.425e3, 5.6e-5,
                                             600e6, 2.8e-4,  4e-13,   1e-2};

typedef enum { Instantiated, InitializationMode, StepMode, Terminated, Failed } Mode;

typedef struct {
    double f11, f12, f21, f22, f23;
} Coefficients;

typedef struct {
    char *name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
    int logging;
    Mode mode;
    double time;
    double valve_cmd;
    double phys[N_PHYS];
    double x0[3];
    double x[3];
    double stop_position;
    Coefficients f;
} Instance;

/* -- physics: ServoPlantC's ----------------------------------------------------------- */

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

static void derivatives(const Coefficients *f, const double x[3], double u, double dx[3]) {
    dx[0] = x[1];
    dx[1] = -f->f11 * x[0] - f->f12 * x[1] + x[2];
    dx[2] = -f->f21 * x[1] - f->f22 * x[2] + f->f23 * u;
}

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

/* -- logging -------------------------------------------------------------------------- */

static void logMessage(Instance *inst, fmi3Status status, const char *category,
                       const char *format, ...) {
    char buffer[1024];
    va_list args;
    if (inst == NULL || inst->log == NULL) return;
    if (status == fmi3OK && !inst->logging) return; /* errors and discards always */
    va_start(args, format);
    vsnprintf(buffer, sizeof(buffer), format, args);
    va_end(args);
    inst->log(inst->environment, status, category, buffer);
}

static fmi3Status unsupported(fmi3Instance instance, const char *function) {
    logMessage((Instance *)instance, fmi3Error, "logStatusError", "%s is not supported.",
               function);
    return fmi3Error;
}

static int allowed(Instance *inst, const char *function, int ok) {
    if (ok) return 1;
    logMessage(inst, fmi3Error, "logStatusError", "%s: not allowed in mode %d.", function,
               (int)inst->mode);
    return 0;
}

static void setDefaults(Instance *inst) {
    int i;
    inst->time = 0.0;
    inst->valve_cmd = 0.0;
    for (i = 0; i < N_PHYS; i++) inst->phys[i] = PHYS_DEFAULTS[i];
    for (i = 0; i < 3; i++) inst->x0[i] = inst->x[i] = 0.0;
    inst->stop_position = 1e300;
    inst->f = coefficients(inst->phys);
}

/* -- the implemented functions -------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    if (instance == NULL) return fmi3Error;
    ((Instance *)instance)->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)instanceEnvironment, (void)logMessage;
    return NULL; /* Co-Simulation only */
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    (void)resourcePath, (void)visible, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    if (instanceName == NULL || instantiationToken == NULL) return NULL;
    if (strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0 || eventModeUsed ||
        earlyReturnAllowed) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "wrong instantiation token, or event mode or early return asked for");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->name = (char *)malloc(strlen(instanceName) + 1);
    if (inst->name == NULL) {
        free(inst);
        return NULL;
    }
    strcpy(inst->name, instanceName);
    inst->environment = instanceEnvironment;
    inst->log = logMessage;
    inst->logging = loggingOn ? 1 : 0;
    inst->mode = Instantiated;
    setDefaults(inst);
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)instanceEnvironment, (void)logMessage, (void)clockUpdate;
    (void)lockPreemption, (void)unlockPreemption;
    return NULL; /* Co-Simulation only */
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return;
    free(inst->name);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *inst = (Instance *)instance;
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (inst == NULL) return fmi3Error;
    if (!allowed(inst, "fmi3EnterInitializationMode", inst->mode == Instantiated))
        return fmi3Error;
    inst->time = startTime;
    inst->mode = InitializationMode;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    int i;
    if (inst == NULL) return fmi3Error;
    if (!allowed(inst, "fmi3ExitInitializationMode", inst->mode == InitializationMode))
        return fmi3Error;
    for (i = 0; i < N_PHYS; i++) {
        if (!(isfinite(inst->phys[i]) && inst->phys[i] > 0.0)) {
            logMessage(inst, fmi3Error, "logStatusError",
                       "fmi3ExitInitializationMode: parameter %s must be finite and > 0, "
                       "got %.17g.",
                       PHYS_NAMES[i], inst->phys[i]);
            inst->mode = Failed;
            return fmi3Error;
        }
    }
    inst->f = coefficients(inst->phys);
    for (i = 0; i < 3; i++) inst->x[i] = inst->x0[i];
    inst->mode = StepMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return fmi3Error;
    inst->mode = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (inst == NULL) return fmi3Error;
    setDefaults(inst);
    inst->mode = Instantiated;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    if (inst == NULL || nValues != nValueReferences) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference r = valueReferences[i];
        if (r == VR_TIME) values[i] = inst->time;
        else if (r == VR_VALVE_CMD) values[i] = inst->valve_cmd;
        else if (r >= VR_PISTON_POS && r <= VR_FORCE_TERM) values[i] = inst->x[r - VR_PISTON_POS];
        else if (r >= VR_M && r < VR_X1_0) values[i] = inst->phys[r - VR_M];
        else if (r >= VR_X1_0 && r <= VR_X3_0) values[i] = inst->x0[r - VR_X1_0];
        else if (r == VR_STOP_POSITION) values[i] = inst->stop_position;
        else {
            logMessage(inst, fmi3Error, "logStatusError",
                       "fmi3GetFloat64: unknown value reference %u.", (unsigned)r);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    Instance *inst = (Instance *)instance;
    size_t i;
    if (inst == NULL || nValues != nValueReferences) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference r = valueReferences[i];
        const int before = inst->mode == Instantiated || inst->mode == InitializationMode;
        if (r == VR_VALVE_CMD) {
            inst->valve_cmd = values[i]; /* a non-finite value is refused by fmi3DoStep */
        } else if (r >= VR_M && r <= VR_STOP_POSITION && before) {
            if (r < VR_X1_0) inst->phys[r - VR_M] = values[i];
            else if (r <= VR_X3_0) inst->x0[r - VR_X1_0] = values[i];
            else inst->stop_position = values[i];
        } else {
            logMessage(inst, fmi3Error, "logStatusError",
                       "fmi3SetFloat64: value reference %u cannot be set now.", (unsigned)r);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = (Instance *)instance;
    const double t = currentCommunicationPoint, h = communicationStepSize;
    long n, k;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst == NULL) return fmi3Error;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->time;
    if (!allowed(inst, "fmi3DoStep", inst->mode == StepMode)) return fmi3Error;
    if (!(isfinite(h) && h > 0.0 && h / MAX_SUBSTEP <= 1e9)) {
        logMessage(inst, fmi3Error, "logStatusError", "fmi3DoStep: bad step size %.17g.", h);
        return fmi3Error;
    }
    if (!isfinite(inst->valve_cmd)) {
        logMessage(inst, fmi3Discard, "logStatusDiscard",
                   "fmi3DoStep: input valve_cmd must be finite, got %g (at t = %.17g).",
                   inst->valve_cmd, t);
        return fmi3Discard;
    }
    /* n = ceil(h / 1e-5); the relative slack keeps 1e-4 / 1e-5 = 10.000000000000002 at 10 */
    n = (long)ceil(h / MAX_SUBSTEP * (1.0 - 1e-12));
    if (n < 1) n = 1;
    for (k = 0; k < n; k++) rk4(&inst->f, inst->x, inst->valve_cmd, h / (double)n);
    inst->time = t + h; /* never accumulated */
    *lastSuccessfulTime = inst->time;
    if (fabs(inst->x[0]) > inst->stop_position) {
        logMessage(inst, fmi3OK, "logEvents",
                   "fmi3DoStep: piston_pos %g beyond stop_position %g at t = %.17g: terminate.",
                   inst->x[0], inst->stop_position, inst->time);
        *terminateSimulation = fmi3True;
    }
    return fmi3OK;
}

/* -- not supported (generated from FMPy's fmi3FunctionTypes.h) ------------------------ */

fmi3Status fmi3EnterEventMode(
        fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterEventMode");
}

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

fmi3Status fmi3UpdateDiscreteStates(
        fmi3Instance instance,
        fmi3Boolean* discreteStatesNeedUpdate,
        fmi3Boolean* terminateSimulation,
        fmi3Boolean* nominalsOfContinuousStatesChanged,
        fmi3Boolean* valuesOfContinuousStatesChanged,
        fmi3Boolean* nextEventTimeDefined,
        fmi3Float64* nextEventTime) {
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(
        fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(
        fmi3Instance instance,
        fmi3Boolean noSetFMUStatePriorToCurrentPoint,
        fmi3Boolean* enterEventMode,
        fmi3Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(
        fmi3Instance instance,
        fmi3Float64 time) {
    (void)time;
    return unsupported(instance, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(
        fmi3Instance instance,
        const fmi3Float64 continuousStates[],
        size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(
        fmi3Instance instance,
        fmi3Float64 derivatives[],
        size_t nContinuousStates) {
    (void)derivatives;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(
        fmi3Instance instance,
        fmi3Float64 eventIndicators[],
        size_t nEventIndicators) {
    (void)eventIndicators;
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(
        fmi3Instance instance,
        fmi3Float64 continuousStates[],
        size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(
        fmi3Instance instance,
        fmi3Float64 nominals[],
        size_t nContinuousStates) {
    (void)nominals;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(
        fmi3Instance instance,
        size_t* nEventIndicators) {
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(
        fmi3Instance instance,
        size_t* nContinuousStates) {
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates");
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

