/*
 * The FMI 3.0 Co-Simulation interface: a thin layer over the plumbing (fmu.c) and the
 * model (model.c), as fmi2.c is for FMI 2.0. No event mode, no intermediate update, no
 * early return; Float64, Int32, Boolean and String variables. Every other function of the
 * API exists (a host may look them all up) and returns fmi3Error with a logged reason.
 */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu.h"

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Fmi3Host;

static void fmi3_log(void *environment, const char *instance_name, FmuStatus status,
                     const char *category, const char *message) {
    const Fmi3Host *host = (const Fmi3Host *)environment;
    (void)instance_name; /* the FMI 3.0 logger knows the instance by its environment */
    if (host->log_message != NULL)
        host->log_message(host->environment, (fmi3Status)status, category, message);
}

static void *allocate(size_t count, size_t size) { return calloc(count, size); }

static void release(void *pointer) { free(pointer); }

#define FMU ((FmuInstance *)instance)
#define CHECK(i) \
    if ((i) == NULL) return fmi3Error

static fmi3Status unsupported(fmi3Instance instance, const char *function, const char *reason) {
    CHECK(instance);
    return (fmi3Status)fmu_unsupported(FMU, function, reason);
}

/* variables of a type the model has none of: only an empty request succeeds */
static fmi3Status none_of_type(fmi3Instance instance, const char *function, size_t nvr) {
    CHECK(instance);
    if (nvr == 0) return fmi3OK;
    fmu_log(FMU, FMU_ERROR, "%s: the model has no variables of this type", function);
    return fmi3Error;
}

/* the arrays of a get/set call: as many values as value references (all variables are
   scalars), and neither array NULL unless both are empty */
static int arrays_ok(fmi3Instance instance, const char *function, const void *vr, size_t nvr,
                     const void *values, size_t nValues) {
    if (nvr != nValues) {
        fmu_log(FMU, FMU_ERROR,
                "%s: %lu values for %lu value references (all variables are scalars)", function,
                (unsigned long)nValues, (unsigned long)nvr);
        return 0;
    }
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        fmu_log(FMU, FMU_ERROR, "%s: valueReferences and values must not be NULL", function);
        return 0;
    }
    return 1;
}

/* -- inquire version, debug logging, instances -------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK(instance);
    return (fmi3Status)fmu_set_debug_logging(FMU, loggingOn, nCategories, categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: " MODEL_IDENTIFIER_STRING
                   " supports Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Fmi3Host *host;
    FmuInstance *fmu;
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : "?";
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* never returns early */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: wrong instantiationToken, expected "
                       INSTANTIATION_TOKEN);
        return NULL;
    }
    if (eventModeUsed) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: hasEventMode is false");
        return NULL;
    }
    host = (Fmi3Host *)calloc(1, sizeof(Fmi3Host));
    if (host == NULL) return NULL;
    host->environment = instanceEnvironment;
    host->log_message = logMessage;
    fmu = fmu_instantiate(name, fmi3_log, host, allocate, release, loggingOn);
    if (fmu == NULL) free(host);
    return fmu;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER_STRING
                   " supports Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    void *host;
    if (instance == NULL) return;
    host = FMU->log_environment;
    fmu_free_instance(FMU);
    free(host);
}

/* -- life cycle ---------------------------------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    FmuStatus status;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK(instance);
    status = fmu_setup_experiment(FMU, "fmi3EnterInitializationMode", startTime);
    if (status != FMU_OK) return (fmi3Status)status;
    return (fmi3Status)fmu_enter_initialization(FMU, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK(instance);
    return (fmi3Status)fmu_exit_initialization(FMU, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterEventMode", "hasEventMode is false");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK(instance);
    return (fmi3Status)fmu_terminate(FMU, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK(instance);
    return (fmi3Status)fmu_reset(FMU);
}

/* -- getters and setters ------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3GetFloat64", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    return (fmi3Status)fmu_get_real(FMU, "fmi3GetFloat64", valueReferences, nValueReferences,
                                    values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3SetFloat64", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    return (fmi3Status)fmu_set_real(FMU, "fmi3SetFloat64", valueReferences, nValueReferences,
                                    values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    size_t i;
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3GetInt32", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        int value = 0;
        if (fmu_get_integer(FMU, "fmi3GetInt32", &valueReferences[i], 1, &value,
                            FMU_TYPE_BIT(FMU_INTEGER)) != FMU_OK)
            return fmi3Error;
        values[i] = (fmi3Int32)value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    fmi3Status status = fmi3OK;
    size_t i;
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3SetInt32", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const int value = (int)values[i];
        if (fmu_set_integer(FMU, "fmi3SetInt32", &valueReferences[i], 1, &value,
                            FMU_TYPE_BIT(FMU_INTEGER)) != FMU_OK)
            status = fmi3Error;
    }
    return status;
}

/* Enumerations (FMI 3.0 gets and sets them as Int64); a value outside int is no item */
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int64 values[], size_t nValues) {
    size_t i;
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3GetInt64", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        int value = 0;
        if (fmu_get_integer(FMU, "fmi3GetInt64", &valueReferences[i], 1, &value,
                            FMU_TYPE_BIT(FMU_ENUMERATION)) != FMU_OK)
            return fmi3Error;
        values[i] = (fmi3Int64)value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int64 values[], size_t nValues) {
    fmi3Status status = fmi3OK;
    size_t i;
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3SetInt64", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        /* out of int's range: 0, which is no item either, so it is refused with the items */
        const int value = values[i] >= INT_MIN && values[i] <= INT_MAX ? (int)values[i] : 0;
        if (fmu_set_integer(FMU, "fmi3SetInt64", &valueReferences[i], 1, &value,
                            FMU_TYPE_BIT(FMU_ENUMERATION)) != FMU_OK)
            status = fmi3Error;
    }
    return status;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    size_t i;
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3GetBoolean", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        int value = 0;
        if (fmu_get_boolean(FMU, "fmi3GetBoolean", &valueReferences[i], 1, &value) != FMU_OK)
            return fmi3Error;
        values[i] = value ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    fmi3Status status = fmi3OK;
    size_t i;
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3SetBoolean", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const int value = values[i] ? 1 : 0;
        if (fmu_set_boolean(FMU, "fmi3SetBoolean", &valueReferences[i], 1, &value) != FMU_OK)
            status = fmi3Error;
    }
    return status;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3String values[], size_t nValues) {
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3GetString", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    return (fmi3Status)fmu_get_string(FMU, "fmi3GetString", valueReferences, nValueReferences,
                                      values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3String values[], size_t nValues) {
    CHECK(instance);
    if (!arrays_ok(instance, "fmi3SetString", valueReferences, nValueReferences, values, nValues))
        return fmi3Error;
    return (fmi3Status)fmu_set_string(FMU, "fmi3SetString", valueReferences, nValueReferences,
                                      values);
}

#define NO_VARIABLES_GET(NAME, TYPE)                                                       \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                    size_t nValueReferences, TYPE values[], size_t nValues) {              \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        return none_of_type(instance, #NAME, nValueReferences);                            \
    }
#define NO_VARIABLES_SET(NAME, TYPE)                                                       \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                    size_t nValueReferences, const TYPE values[], size_t nValues) {        \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        return none_of_type(instance, #NAME, nValueReferences);                            \
    }

NO_VARIABLES_GET(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES_GET(fmi3GetInt8, fmi3Int8)
NO_VARIABLES_GET(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES_GET(fmi3GetInt16, fmi3Int16)
NO_VARIABLES_GET(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES_GET(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES_GET(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES_SET(fmi3SetFloat32, fmi3Float32)
NO_VARIABLES_SET(fmi3SetInt8, fmi3Int8)
NO_VARIABLES_SET(fmi3SetUInt8, fmi3UInt8)
NO_VARIABLES_SET(fmi3SetInt16, fmi3Int16)
NO_VARIABLES_SET(fmi3SetUInt16, fmi3UInt16)
NO_VARIABLES_SET(fmi3SetUInt32, fmi3UInt32)
NO_VARIABLES_SET(fmi3SetUInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return none_of_type(instance, "fmi3GetBinary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return none_of_type(instance, "fmi3SetBinary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    return none_of_type(instance, "fmi3GetClock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    return none_of_type(instance, "fmi3SetClock", nValueReferences);
}

/* -- dependencies ---------------------------------------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies",
                       "dependencies are in the model description");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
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
    return unsupported(instance, "fmi3GetVariableDependencies",
                       "dependencies are in the model description");
}

/* -- FMU state ------------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(instance);
    return (fmi3Status)fmu_get_state(FMU, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK(instance);
    return (fmi3Status)fmu_set_state(FMU, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(instance);
    return (fmi3Status)fmu_free_state(FMU, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    CHECK(instance);
    if (size == NULL) return fmi3Error;
    *size = fmu_serialized_size(FMU, FMUState);
    if (*size == 0) {
        fmu_log(FMU, FMU_ERROR, "fmi3SerializedFMUStateSize: not a state of this FMU");
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK(instance);
    return (fmi3Status)fmu_serialize(FMU, FMUState, (unsigned char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK(instance);
    return (fmi3Status)fmu_deserialize(FMU, (const unsigned char *)serializedState, size,
                                       FMUState);
}

/* -- derivatives ----------------------------------------------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative",
                       "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

/* -- configuration mode, clocks, model exchange: not provided ---------------------------------- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode", "there are no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode", "there are no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal", "there are no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction", "there are no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal", "there are no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction", "there are no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal", "there are no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction", "there are no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal", "there are no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction", "there are no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates is false");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates", "hasEventMode is false");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterContinuousTimeMode", "Co-Simulation only");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep", "Co-Simulation only");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return unsupported(instance, "fmi3SetTime", "Co-Simulation only");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates", "Co-Simulation only");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives", "Co-Simulation only");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators;
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators", "Co-Simulation only");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates", "Co-Simulation only");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals;
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates", "Co-Simulation only");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    CHECK(instance);
    if (nEventIndicators != NULL) *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    CHECK(instance);
    if (nContinuousStates != NULL) *nContinuousStates = 0;
    return fmi3OK;
}

/* -- co-simulation ----------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterStepMode", "hasEventMode is false (step mode follows "
                                                      "fmi3ExitInitializationMode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    FmuStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(instance);
    status = fmu_do_step(FMU, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = FMU->data.time;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition", "Co-Simulation only");
}
