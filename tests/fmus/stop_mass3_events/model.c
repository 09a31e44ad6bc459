/*
 * StopMass3Events: the StopMass model (../stop_mass/model.c, included whole) as an FMI 3.0 Model
 * Exchange FMU, a test fixture of the FMI 3.0 names of the Model Exchange support: each fmi3
 * function below calls the FMI 2.0 one of the same model (the instance is StopMass's own).
 * The event indicator is the variable z (value reference 14). A time event is added, so that
 * both kinds of event are tested: at t = KICK_TIME (between two communication points of
 * 1 ms) the velocity jumps by KICK (a kick away from the stop; none while the mass rests on
 * it), announced as nextEventTime from the initial event iteration on; it asks for
 * completedIntegratorStep (which asks for no event). The functions that Model
 * Exchange of this model does not use are exported (FMPy loads every FMI 3.0 function) and
 * refuse with fmi3Error.
 *
 * Plain C99 and libm: cc -std=c99 -O2 -shared -fPIC -I<fmpy>/c-code model.c -lm
 * (every function exported: -fvisibility=default)
 */
#include <stdlib.h>

#include "../stop_mass/model.c"
#include "fmi3FunctionTypes.h"

#define VR_Z 14
#define KICK_TIME 0.2505
#define KICK (-0.2)

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int kicked; /* the time event has happened */
} Environment;

#define ENVIRONMENT(c) ((Environment *)((Instance *)(c))->cb.componentEnvironment)

static void log2to3(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    const Environment *e = (const Environment *)env;
    char text[1024];
    va_list args;
    (void)name;
    if (e->log == NULL) return;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    e->log(e->env, (fmi3Status)status, category, text);
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

#define S(call) ((fmi3Status)(call))

const char *fmi3GetVersion(void) { return "3.0"; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                               const fmi3String cat[]) {
    return S(fmi2SetDebugLogging(c, on ? fmi2True : fmi2False, n, cat));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token,
                                          fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    fmi2CallbackFunctions cb;
    fmi2Component c;
    Environment *e = (Environment *)calloc(1, sizeof *e);
    (void)resources;
    if (e == NULL) return NULL;
    e->env = env;
    e->log = log;
    cb.logger = log2to3;
    cb.allocateMemory = allocate;
    cb.freeMemory = free;
    cb.stepFinished = NULL;
    cb.componentEnvironment = e;
    c = fmi2Instantiate(name, fmi2ModelExchange, token, "", &cb, visible ? fmi2True : fmi2False,
                        loggingOn ? fmi2True : fmi2False);
    if (c == NULL) free(e);
    return c;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *m = (Instance *)c;
    void *e;
    if (m == NULL) return;
    e = m->cb.componentEnvironment;
    fmi2FreeInstance(c);
    free(e);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stopDefined,
                                       fmi3Float64 stop) {
    fmi2Status s = fmi2SetupExperiment(c, tolDefined ? fmi2True : fmi2False, tol, start,
                                       stopDefined ? fmi2True : fmi2False, stop);
    return s > fmi2Warning ? S(s) : S(fmi2EnterInitializationMode(c));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return S(fmi2ExitInitializationMode(c)); }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { return S(fmi2EnterEventMode(c)); }
fmi3Status fmi3Terminate(fmi3Instance c) { return S(fmi2Terminate(c)); }
fmi3Status fmi3Reset(fmi3Instance c) {
    ENVIRONMENT(c)->kicked = 0;
    return S(fmi2Reset(c));
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t n) {
    size_t i;
    if (n != nvr) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi2Status s = vr[i] == VR_Z ? fmi2GetEventIndicators(c, &values[i], 1)
                                     : fmi2GetReal(c, &vr[i], 1, &values[i]);
        if (s > fmi2Warning) return S(s);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t n) {
    return n != nvr ? fmi3Error : S(fmi2SetReal(c, vr, nvr, values));
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return S(fmi2EnterContinuousTimeMode(c));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminate) {
    fmi2Boolean event = fmi2False, stop = fmi2False;
    fmi2Status s = fmi2CompletedIntegratorStep(c, noSetPrior ? fmi2True : fmi2False, &event,
                                               &stop);
    *enterEventMode = event ? fmi3True : fmi3False;
    *terminate = stop ? fmi3True : fmi3False;
    return S(s);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needUpdate,
                                    fmi3Boolean *terminate, fmi3Boolean *nominalsChanged,
                                    fmi3Boolean *valuesChanged, fmi3Boolean *nextDefined,
                                    fmi3Float64 *next) {
    Instance *m = (Instance *)c;
    Environment *e = ENVIRONMENT(c);
    fmi2EventInfo info;
    fmi2Status s = fmi2NewDiscreteStates(c, &info);
    *needUpdate = info.newDiscreteStatesNeeded ? fmi3True : fmi3False;
    *terminate = info.terminateSimulation ? fmi3True : fmi3False;
    *nominalsChanged = info.nominalsOfContinuousStatesChanged ? fmi3True : fmi3False;
    *valuesChanged = info.valuesOfContinuousStatesChanged ? fmi3True : fmi3False;
    if (!e->kicked && m->time >= KICK_TIME - 1e-12) { /* the time event */
        e->kicked = 1;
        if (!m->contact) {
            m->s[1] += KICK;
            *valuesChanged = fmi3True;
        }
    }
    *nextDefined = e->kicked ? fmi3False : fmi3True;
    *next = KICK_TIME;
    return S(s);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { return S(fmi2SetTime(c, t)); }

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    return S(fmi2SetContinuousStates(c, x, n));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
    return S(fmi2GetDerivatives(c, dx, n));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
    return S(fmi2GetEventIndicators(c, z, n));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    return S(fmi2GetContinuousStates(c, x, n));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    return S(fmi2GetNominalsOfContinuousStates(c, x, n));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)c;
    *n = 1;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)c;
    *n = 3;
    return fmi3OK;
}

/* not supported: (any arguments) fmi3Error */
#define REFUSED(name) \
    int name(void);  \
    int name(void) { return (int)fmi3Error; }
REFUSED(fmi3ActivateModelPartition)
REFUSED(fmi3DeserializeFMUState)
REFUSED(fmi3DoStep)
REFUSED(fmi3EnterConfigurationMode)
REFUSED(fmi3EnterStepMode)
REFUSED(fmi3EvaluateDiscreteStates)
REFUSED(fmi3ExitConfigurationMode)
REFUSED(fmi3FreeFMUState)
REFUSED(fmi3GetAdjointDerivative)
REFUSED(fmi3GetBinary)
REFUSED(fmi3GetBoolean)
REFUSED(fmi3GetClock)
REFUSED(fmi3GetDirectionalDerivative)
REFUSED(fmi3GetFMUState)
REFUSED(fmi3GetFloat32)
REFUSED(fmi3GetInt16)
REFUSED(fmi3GetInt32)
REFUSED(fmi3GetInt64)
REFUSED(fmi3GetInt8)
REFUSED(fmi3GetIntervalDecimal)
REFUSED(fmi3GetIntervalFraction)
REFUSED(fmi3GetNumberOfVariableDependencies)
REFUSED(fmi3GetOutputDerivatives)
REFUSED(fmi3GetShiftDecimal)
REFUSED(fmi3GetShiftFraction)
REFUSED(fmi3GetString)
REFUSED(fmi3GetUInt16)
REFUSED(fmi3GetUInt32)
REFUSED(fmi3GetUInt64)
REFUSED(fmi3GetUInt8)
REFUSED(fmi3GetVariableDependencies)
REFUSED(fmi3InstantiateCoSimulation)
REFUSED(fmi3InstantiateScheduledExecution)
REFUSED(fmi3SerializeFMUState)
REFUSED(fmi3SerializedFMUStateSize)
REFUSED(fmi3SetBinary)
REFUSED(fmi3SetBoolean)
REFUSED(fmi3SetClock)
REFUSED(fmi3SetFMUState)
REFUSED(fmi3SetFloat32)
REFUSED(fmi3SetInt16)
REFUSED(fmi3SetInt32)
REFUSED(fmi3SetInt64)
REFUSED(fmi3SetInt8)
REFUSED(fmi3SetIntervalDecimal)
REFUSED(fmi3SetIntervalFraction)
REFUSED(fmi3SetShiftDecimal)
REFUSED(fmi3SetShiftFraction)
REFUSED(fmi3SetString)
REFUSED(fmi3SetUInt16)
REFUSED(fmi3SetUInt32)
REFUSED(fmi3SetUInt64)
REFUSED(fmi3SetUInt8)
