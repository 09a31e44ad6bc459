/*
 * The plumbing shared by the FMI 2.0 and FMI 3.0 interfaces (fmi2.c, fmi3.c) of one
 * model (model.c): the instance and its modes, logging by category, the variable table's
 * get/set rules, parameter (re)validation, stepping, and the FMU state.
 *
 * It behaves as the project's Python FMUs (controller_fmu/slave_base.py) do:
 *
 * - values live in one table indexed by value reference; inputs can be set at any time,
 *   fixed parameters until exitInitializationMode, tunable parameters at any time (a
 *   change after initialisation is validated and applied before the next step);
 * - exitInitializationMode validates every parameter with the Python core's rules and
 *   messages; an invalid one is logged (logStatusError) and returns an error status,
 *   after which every doStep is refused with the message;
 * - a step the model refuses (a non-finite input, a diverging state, a communication step
 *   longer than the controller's sample time) returns discard with the message in
 *   logStatusDiscard, the state as before the step; the host keeps running;
 * - the FMU state is a copy of the instance data (values, mode, model state), so get,
 *   set and (de)serialisation continue bit for bit;
 * - nothing a host passes is trusted (issue 14): NULL pointers, value references, array
 *   counts, strings of any length and bytes, steps of any size (the controller takes at
 *   most one sample per call) and serialised states (a CRC-32 of the
 *   whole state, then every field, count, enum value and index checked before use) are
 *   refused with a logged message and an error or discard status.
 *
 * No global mutable state: every instance is independent.
 */
#ifndef MTN_FMU_H
#define MTN_FMU_H

#include "model.h"

typedef void (*FmuLogFunction)(void *environment, const char *instance_name, FmuStatus status,
                               const char *category, const char *message);
typedef void *(*FmuAllocate)(size_t count, size_t size);
typedef void (*FmuRelease)(void *pointer);

typedef enum {
    FMU_MODE_INSTANTIATED = 1 << 0,
    FMU_MODE_INITIALIZATION = 1 << 1,
    FMU_MODE_STEP = 1 << 2,
    FMU_MODE_TERMINATED = 1 << 3,
    FMU_MODE_ERROR = 1 << 4
} FmuMode;

/* Everything an FMU state holds (plain data: copied and serialised byte for byte). */
typedef struct {
    FmuMode mode;
    double start_time;
    double time;        /* end of the last successful step */
    int retune_pending; /* a tunable parameter changed since the last step */
    int invalid;        /* the parameters were invalid at initialisation */
    char failure[FMU_MESSAGE_SIZE];
    FmuValues values;
    FmuValues applied; /* the values the model was last built or retuned from */
    ModelData model;
} FmuData;

typedef struct {
    char instance_name[256];
    void *log_environment;
    FmuLogFunction log;
    FmuAllocate allocate;
    FmuRelease release;
    unsigned log_mask;
    /* the last doStep was discarded: fmi2Terminated reads true, so that a master that
       retries a discarded step (FMPy's simulate_fmu) ends the run instead of hanging */
    int step_discarded;
    FmuData data;
} FmuInstance;

/* the log categories (the same as the Python FMUs'), as bits of log_mask */
#define FMU_LOG_EVENTS (1u << 0)
#define FMU_LOG_WARNING (1u << 1)
#define FMU_LOG_DISCARD (1u << 2)
#define FMU_LOG_ERROR (1u << 3)
#define FMU_LOG_FATAL (1u << 4)

FmuInstance *fmu_instantiate(const char *instance_name, FmuLogFunction log, void *environment,
                             FmuAllocate allocate, FmuRelease release, int logging_on);
void fmu_free_instance(FmuInstance *fmu);

/* log a message with the category of its status (logEvents for FMU_OK) */
void fmu_log(FmuInstance *fmu, FmuStatus status, const char *format, ...);

FmuStatus fmu_set_debug_logging(FmuInstance *fmu, int logging_on, size_t count,
                                const char *const categories[]);
FmuStatus fmu_setup_experiment(FmuInstance *fmu, const char *function, double start_time);
FmuStatus fmu_enter_initialization(FmuInstance *fmu, const char *function);
FmuStatus fmu_exit_initialization(FmuInstance *fmu, const char *function);
FmuStatus fmu_terminate(FmuInstance *fmu, const char *function);
FmuStatus fmu_reset(FmuInstance *fmu);
FmuStatus fmu_do_step(FmuInstance *fmu, const char *function, double t, double h);

FmuStatus fmu_get_real(FmuInstance *fmu, const char *function, const unsigned vr[], size_t nvr,
                       double value[]);
/* the types an integer getter or setter serves (FMI 2.0's Integer functions: both;
   FMI 3.0: fmi3GetInt32 Integer, fmi3GetInt64 Enumeration), as a mask of FMU_TYPE_BIT */
#define FMU_TYPE_BIT(type) (1u << (type))
FmuStatus fmu_get_integer(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, int value[], unsigned types);
FmuStatus fmu_get_boolean(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, int value[]);
FmuStatus fmu_get_string(FmuInstance *fmu, const char *function, const unsigned vr[],
                         size_t nvr, const char *value[]);
FmuStatus fmu_set_real(FmuInstance *fmu, const char *function, const unsigned vr[], size_t nvr,
                       const double value[]);
/* an Enumeration's value outside 1 .. item_count is refused (logged, FMU_ERROR, ignored) */
FmuStatus fmu_set_integer(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, const int value[], unsigned types);
FmuStatus fmu_set_boolean(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, const int value[]);
FmuStatus fmu_set_string(FmuInstance *fmu, const char *function, const unsigned vr[],
                         size_t nvr, const char *const value[]);

/* FMU states: opaque copies of FmuData. Serialised (fmu.c has the layout): a header with
   the instantiation token, the sizes and a CRC-32, then the mode, flags, times, every
   value by type, and the model's portable state (for the controller the bytes of
   mtn_fmu.controller.ControllerState.to_bytes()). */
FmuStatus fmu_get_state(FmuInstance *fmu, void **state);
FmuStatus fmu_set_state(FmuInstance *fmu, const void *state);
FmuStatus fmu_free_state(FmuInstance *fmu, void **state);
size_t fmu_serialized_size(const FmuInstance *fmu, const void *state);
FmuStatus fmu_serialize(FmuInstance *fmu, const void *state, unsigned char *buffer, size_t size);
FmuStatus fmu_deserialize(FmuInstance *fmu, const unsigned char *buffer, size_t size,
                          void **state);

/* a status the FMI function refuses with (logged) */
FmuStatus fmu_unsupported(FmuInstance *fmu, const char *function, const char *reason);

#endif
