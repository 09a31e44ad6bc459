/*
 * The FMI 2.0 Co-Simulation interface: a thin layer over the plumbing (fmu.c) and the
 * model (model.c). Only the CS functions are provided; everything unsupported returns
 * fmi2Error with a logged reason.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu.h"

/* What the instance keeps of the host: its callbacks (the logger is printf-like). */
typedef struct {
    fmi2CallbackFunctions functions;
} Fmi2Host;

static void fmi2_log(void *environment, const char *instance_name, FmuStatus status,
                     const char *category, const char *message) {
    const Fmi2Host *host = (const Fmi2Host *)environment;
    char escaped[4 * FMU_MESSAGE_SIZE];
    size_t j = 0;
    /* the logger treats the message as a format: escape '%' */
    for (; *message != '\0' && j + 2 < sizeof(escaped); message++) {
        if (*message == '%') escaped[j++] = '%';
        escaped[j++] = *message;
    }
    escaped[j] = '\0';
    if (host->functions.logger != NULL)
        host->functions.logger(host->functions.componentEnvironment, instance_name,
                               (fmi2Status)status, category, escaped);
}

#define FMU ((FmuInstance *)c)
/* FMI 2.0 gets and sets an Enumeration as an Integer */
#define FMI2_INTEGERS (FMU_TYPE_BIT(FMU_INTEGER) | FMU_TYPE_BIT(FMU_ENUMERATION))
#define CHECK(c) \
    if ((c) == NULL) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK(c);
    return (fmi2Status)fmu_set_debug_logging(FMU, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Fmi2Host *host;
    FmuInstance *fmu;
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : "?";
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->logger == NULL) return NULL;
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                          "fmi2Instantiate: allocateMemory and freeMemory are required");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                          "fmi2Instantiate: " MODEL_IDENTIFIER_STRING
                          " supports Co-Simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                          "fmi2Instantiate: wrong GUID, expected " INSTANTIATION_TOKEN);
        return NULL;
    }
    host = (Fmi2Host *)functions->allocateMemory(1, sizeof(Fmi2Host));
    if (host == NULL) return NULL;
    host->functions = *functions; /* the host's struct need not outlive the call */
    fmu = fmu_instantiate(name, fmi2_log, host, functions->allocateMemory,
                          functions->freeMemory, loggingOn);
    if (fmu == NULL) {
        functions->freeMemory(host);
        return NULL;
    }
    return fmu;
}

void fmi2FreeInstance(fmi2Component c) {
    Fmi2Host *host;
    fmi2CallbackFreeMemory release;
    if (c == NULL) return;
    host = (Fmi2Host *)FMU->log_environment;
    release = host->functions.freeMemory;
    fmu_free_instance(FMU);
    release(host);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK(c);
    return (fmi2Status)fmu_setup_experiment(FMU, "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)fmu_enter_initialization(FMU, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)fmu_exit_initialization(FMU, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)fmu_terminate(FMU, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)fmu_reset(FMU);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)fmu_get_real(FMU, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    CHECK(c);
    return (fmi2Status)fmu_get_integer(FMU, "fmi2GetInteger", vr, nvr, value, FMI2_INTEGERS);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    CHECK(c);
    return (fmi2Status)fmu_get_boolean(FMU, "fmi2GetBoolean", vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    CHECK(c);
    return (fmi2Status)fmu_get_string(FMU, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)fmu_set_real(FMU, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    CHECK(c);
    return (fmi2Status)fmu_set_integer(FMU, "fmi2SetInteger", vr, nvr, value, FMI2_INTEGERS);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    CHECK(c);
    return (fmi2Status)fmu_set_boolean(FMU, "fmi2SetBoolean", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    CHECK(c);
    return (fmi2Status)fmu_set_string(FMU, "fmi2SetString", vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)fmu_get_state(FMU, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(c);
    return (fmi2Status)fmu_set_state(FMU, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)fmu_free_state(FMU, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK(c);
    if (size == NULL) return fmi2Error;
    *size = fmu_serialized_size(FMU, FMUstate);
    if (*size == 0) {
        fmu_log(FMU, FMU_ERROR, "fmi2SerializedFMUstateSize: not a state of this FMU");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    CHECK(c);
    return (fmi2Status)fmu_serialize(FMU, FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)fmu_deserialize(FMU, (const unsigned char *)serializedState, size,
                                       FMUstate);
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
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetDirectionalDerivative",
                                       "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2SetRealInputDerivatives",
                                       "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetRealOutputDerivatives",
                                       "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c);
    return (fmi2Status)fmu_do_step(FMU, "fmi2DoStep", currentCommunicationPoint,
                                   communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(c);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = FMU->data.time;
        return fmi2OK;
    }
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetRealStatus",
                                       "only fmi2LastSuccessfulTime is available");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetIntegerStatus", "no integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(c);
    if (s == fmi2Terminated && value != NULL) {
        *value = FMU->step_discarded ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetBooleanStatus", "only fmi2Terminated is available");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    CHECK(c);
    return (fmi2Status)fmu_unsupported(FMU, "fmi2GetStringStatus", "no string status is defined");
}
