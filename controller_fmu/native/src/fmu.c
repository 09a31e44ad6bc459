/*
 * The plumbing shared by fmi2.c and fmi3.c (see fmu.h). Portable C99.
 */
#include "fmu.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* -------------------------------------------------------------------------------------- */
/* messages                                                                                 */
/* -------------------------------------------------------------------------------------- */

void fmu_append(char *buffer, size_t size, const char *format, ...) {
    size_t used;
    va_list args;
    if (buffer == NULL || size == 0) return;
    used = strlen(buffer);
    if (used + 1 >= size) return;
    va_start(args, format);
    vsnprintf(buffer + used, size - used, format, args);
    va_end(args);
}

void fmu_repr(double x, char *out, size_t size) {
    char buf[48], digits[24];
    int precision, k = 0, exponent, decpt, i;
    const char *p;
    char *end = NULL;
    size_t n = 0;
    char text[64];

    if (isnan(x)) {
        snprintf(out, size, "nan");
        return;
    }
    if (isinf(x)) {
        snprintf(out, size, x > 0 ? "inf" : "-inf");
        return;
    }
    if (x == 0.0) {
        snprintf(out, size, signbit(x) ? "-0.0" : "0.0");
        return;
    }
    /* the shortest correctly rounded decimal that reads back as x (Python's repr) */
    for (precision = 1; precision <= 17; precision++) {
        snprintf(buf, sizeof(buf), "%.*e", precision - 1, x);
        if (strtod(buf, NULL) == x) break;
    }
    p = buf;
    if (*p == '-') {
        text[n++] = '-';
        p++;
    }
    for (; *p != '\0' && *p != 'e'; p++)
        if (*p >= '0' && *p <= '9' && k < (int)sizeof(digits) - 1) digits[k++] = *p;
    digits[k] = '\0';
    exponent = (int)strtol(p + 1, &end, 10);
    while (k > 1 && digits[k - 1] == '0') digits[--k] = '\0';
    decpt = exponent + 1;
    if (decpt > -4 && decpt <= 16) {
        if (decpt <= 0) {
            text[n++] = '0';
            text[n++] = '.';
            for (i = 0; i < -decpt; i++) text[n++] = '0';
            for (i = 0; i < k; i++) text[n++] = digits[i];
        } else if (decpt >= k) {
            for (i = 0; i < k; i++) text[n++] = digits[i];
            for (i = k; i < decpt; i++) text[n++] = '0';
            text[n++] = '.';
            text[n++] = '0';
        } else {
            for (i = 0; i < decpt; i++) text[n++] = digits[i];
            text[n++] = '.';
            for (i = decpt; i < k; i++) text[n++] = digits[i];
        }
        text[n] = '\0';
    } else {
        text[n++] = digits[0];
        if (k > 1) {
            text[n++] = '.';
            for (i = 1; i < k; i++) text[n++] = digits[i];
        }
        text[n] = '\0';
        snprintf(text + n, sizeof(text) - n, "e%c%02d", exponent < 0 ? '-' : '+',
                 exponent < 0 ? -exponent : exponent);
    }
    snprintf(out, size, "%s", text);
}

static unsigned category_bit(FmuStatus status) {
    switch (status) {
        case FMU_OK: return FMU_LOG_EVENTS;
        case FMU_WARNING: return FMU_LOG_WARNING;
        case FMU_DISCARD: return FMU_LOG_DISCARD;
        case FMU_ERROR: return FMU_LOG_ERROR;
        case FMU_FATAL: return FMU_LOG_FATAL;
    }
    return FMU_LOG_ERROR;
}

static const char *category_name(FmuStatus status) {
    switch (status) {
        case FMU_OK: return "logEvents";
        case FMU_WARNING: return "logStatusWarning";
        case FMU_DISCARD: return "logStatusDiscard";
        case FMU_ERROR: return "logStatusError";
        case FMU_FATAL: return "logStatusFatal";
    }
    return "logStatusError";
}

/* The length of the well-formed UTF-8 sequence at s (1 .. 4), or 0 if there is none. */
static size_t utf8_sequence(const unsigned char *s) {
    size_t length, i;
    if (s[0] < 0x80) return 1;
    if (s[0] >= 0xc2 && s[0] <= 0xdf) length = 2;
    else if (s[0] >= 0xe0 && s[0] <= 0xef) length = 3;
    else if (s[0] >= 0xf0 && s[0] <= 0xf4) length = 4;
    else return 0;
    for (i = 1; i < length; i++)
        if ((s[i] & 0xc0) != 0x80) return 0;
    /* no overlong forms, no surrogates, nothing above U+10FFFF */
    if ((s[0] == 0xe0 && s[1] < 0xa0) || (s[0] == 0xed && s[1] > 0x9f) ||
        (s[0] == 0xf0 && s[1] < 0x90) || (s[0] == 0xf4 && s[1] > 0x8f))
        return 0;
    return length;
}

/* A name cut to its buffer may end inside a UTF-8 sequence: drop that sequence's start. */
static void cut_partial_utf8(char *text) {
    size_t end = strlen(text);
    while (end > 0 && ((unsigned char)text[end - 1] & 0xc0) == 0x80) end--;
    if (end > 0 && (unsigned char)text[end - 1] >= 0xc0 &&
        utf8_sequence((const unsigned char *)text + end - 1) == 0)
        text[end - 1] = '\0';
}

void fmu_log(FmuInstance *fmu, FmuStatus status, const char *format, ...) {
    char message[2 * FMU_MESSAGE_SIZE];
    unsigned char *p;
    va_list args;
    if (fmu == NULL || fmu->log == NULL || !(fmu->log_mask & category_bit(status))) return;
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    /* a message quotes what the host passed (instance names, strings, categories), in any
       bytes: hosts decode messages as UTF-8, so a byte that is not is written as '?' */
    for (p = (unsigned char *)message; *p != '\0';) {
        const size_t length = utf8_sequence(p);
        if (length == 0)
            *p++ = '?';
        else
            p += length;
    }
    fmu->log(fmu->log_environment, fmu->instance_name, status, category_name(status), message);
}

/* -------------------------------------------------------------------------------------- */
/* life cycle                                                                               */
/* -------------------------------------------------------------------------------------- */

static void start_values(FmuValues *values) {
    int vr;
    memset(values, 0, sizeof(*values));
    for (vr = 0; vr < N_VARIABLES; vr++) {
        const FmuVariable *var = &MODEL_VARIABLES[vr];
        values->real[vr] = var->start_real;
        values->integer[vr] = var->start_integer;
        if (var->start_string != NULL)
            snprintf(values->string[vr], FMU_STRING_SIZE, "%s", var->start_string);
    }
    model_set_defaults(values);
}

static void reset_data(FmuData *data) {
    data->mode = FMU_MODE_INSTANTIATED;
    data->start_time = 0.0;
    data->time = 0.0;
    data->retune_pending = 0;
    data->invalid = 0;
    data->failure[0] = '\0';
    start_values(&data->values);
    data->applied = data->values;
    model_reset(&data->model);
}

FmuInstance *fmu_instantiate(const char *instance_name, FmuLogFunction log, void *environment,
                             FmuAllocate allocate, FmuRelease release, int logging_on) {
    FmuInstance *fmu;
    if (allocate == NULL || release == NULL) return NULL;
    fmu = (FmuInstance *)allocate(1, sizeof(FmuInstance));
    if (fmu == NULL) return NULL;
    memset(fmu, 0, sizeof(*fmu));
    snprintf(fmu->instance_name, sizeof(fmu->instance_name), "%s",
             instance_name != NULL ? instance_name : "?");
    cut_partial_utf8(fmu->instance_name);
    fmu->log = log;
    fmu->log_environment = environment;
    fmu->allocate = allocate;
    fmu->release = release;
    /* errors and warnings are reported unless switched off; events with logging on */
    fmu->log_mask = FMU_LOG_WARNING | FMU_LOG_DISCARD | FMU_LOG_ERROR | FMU_LOG_FATAL;
    if (logging_on) fmu->log_mask |= FMU_LOG_EVENTS;
    reset_data(&fmu->data);
    fmu_log(fmu, FMU_OK, "%s instantiated", MODEL_IDENTIFIER_STRING);
    return fmu;
}

void fmu_free_instance(FmuInstance *fmu) {
    if (fmu == NULL) return;
    fmu->release(fmu);
}

FmuStatus fmu_set_debug_logging(FmuInstance *fmu, int logging_on, size_t count,
                                const char *const categories[]) {
    static const char *const names[5] = {"logEvents", "logStatusWarning", "logStatusDiscard",
                                         "logStatusError", "logStatusFatal"};
    size_t i;
    unsigned bits = 0;
    if (count == 0) {
        bits = FMU_LOG_EVENTS | FMU_LOG_WARNING | FMU_LOG_DISCARD | FMU_LOG_ERROR |
               FMU_LOG_FATAL;
    } else {
        if (categories == NULL) {
            fmu_log(fmu, FMU_ERROR, "setDebugLogging: categories must not be NULL");
            return FMU_ERROR;
        }
        for (i = 0; i < count; i++) {
            int j, found = 0;
            for (j = 0; j < 5; j++) {
                if (categories[i] != NULL && strcmp(categories[i], names[j]) == 0) {
                    bits |= 1u << j;
                    found = 1;
                }
            }
            if (!found) {
                fmu_log(fmu, FMU_ERROR, "setDebugLogging: unknown log category \"%s\"",
                        categories[i] != NULL ? categories[i] : "(null)");
                return FMU_ERROR;
            }
        }
    }
    if (logging_on)
        fmu->log_mask |= bits;
    else
        fmu->log_mask &= ~bits;
    return FMU_OK;
}

static const char *mode_name(FmuMode mode) {
    switch (mode) {
        case FMU_MODE_INSTANTIATED: return "Instantiated";
        case FMU_MODE_INITIALIZATION: return "InitializationMode";
        case FMU_MODE_STEP: return "StepMode";
        case FMU_MODE_TERMINATED: return "Terminated";
        case FMU_MODE_ERROR: return "Error";
    }
    return "unknown";
}

static int allowed(FmuInstance *fmu, const char *function, int modes) {
    if (fmu->data.mode & modes) return 1;
    fmu_log(fmu, FMU_ERROR, "%s: not allowed in state %s", function, mode_name(fmu->data.mode));
    return 0;
}

FmuStatus fmu_setup_experiment(FmuInstance *fmu, const char *function, double start_time) {
    char text[32];
    if (!allowed(fmu, function, FMU_MODE_INSTANTIATED)) return FMU_ERROR;
    if (!isfinite(start_time)) {
        fmu_repr(start_time, text, sizeof(text));
        fmu_log(fmu, FMU_ERROR, "%s: startTime must be finite, got %s", function, text);
        return FMU_ERROR;
    }
    fmu->data.start_time = start_time;
    fmu->data.time = start_time;
    return FMU_OK;
}

FmuStatus fmu_enter_initialization(FmuInstance *fmu, const char *function) {
    if (!allowed(fmu, function, FMU_MODE_INSTANTIATED)) return FMU_ERROR;
    fmu->data.mode = FMU_MODE_INITIALIZATION;
    return FMU_OK;
}

FmuStatus fmu_exit_initialization(FmuInstance *fmu, const char *function) {
    char reason[FMU_MESSAGE_SIZE];
    FmuStatus status;
    if (!allowed(fmu, function, FMU_MODE_INITIALIZATION)) return FMU_ERROR;
    reason[0] = '\0';
    status = model_initialize(&fmu->data.model, &fmu->data.values, reason, sizeof(reason));
    if (status > FMU_WARNING) {
        fmu->data.invalid = 1;
        fmu->data.mode = FMU_MODE_ERROR;
        snprintf(fmu->data.failure, sizeof(fmu->data.failure), "invalid parameters: %s",
                 reason);
        fmu_log(fmu, FMU_ERROR, "%s", fmu->data.failure);
        return FMU_ERROR;
    }
    fmu->data.mode = FMU_MODE_STEP;
    fmu->data.retune_pending = 0;
    fmu->data.applied = fmu->data.values;
    fmu_log(fmu, FMU_OK, "%s initialised", MODEL_IDENTIFIER_STRING);
    return FMU_OK;
}

FmuStatus fmu_terminate(FmuInstance *fmu, const char *function) {
    if (!allowed(fmu, function, FMU_MODE_STEP)) return FMU_ERROR;
    fmu->data.mode = FMU_MODE_TERMINATED;
    return FMU_OK;
}

FmuStatus fmu_reset(FmuInstance *fmu) {
    reset_data(&fmu->data);
    fmu_log(fmu, FMU_OK, "reset");
    return FMU_OK;
}

FmuStatus fmu_do_step(FmuInstance *fmu, const char *function, double t, double h) {
    char reason[FMU_MESSAGE_SIZE], text[32];
    FmuStatus status;
    if (fmu->data.mode == FMU_MODE_ERROR && fmu->data.invalid) {
        fmu_log(fmu, FMU_ERROR, "step refused: %s", fmu->data.failure);
        return FMU_ERROR;
    }
    if (!allowed(fmu, function, FMU_MODE_STEP)) return FMU_ERROR;
    reason[0] = '\0';
    fmu->step_discarded = 1; /* until the step is taken */
    if (fmu->data.retune_pending) {
        status = model_retune(&fmu->data.model, &fmu->data.values, reason, sizeof(reason));
        if (status > FMU_WARNING) { /* the model keeps its old parameters */
            fmu_log(fmu, FMU_DISCARD, "step refused: invalid parameters: %s", reason);
            return FMU_DISCARD;
        }
        fmu->data.retune_pending = 0;
        fmu->data.applied = fmu->data.values;
        fmu_log(fmu, FMU_OK, "parameters retuned");
    }
    if (!(isfinite(t) && isfinite(h) && isfinite(t + h))) {
        fmu_log(fmu, FMU_ERROR, "%s: the communication point and step must be finite", function);
        return FMU_ERROR;
    }
    /* the model sees the time from the start: the controller's sample instants are k h */
    status = model_do_step(&fmu->data.model, &fmu->data.values, t - fmu->data.start_time, h,
                           reason, sizeof(reason));
    if (status > FMU_WARNING) {
        fmu_repr(t, text, sizeof(text));
        fmu_log(fmu, status, "step at t=%s refused: %s", text, reason);
        return status;
    }
    fmu->data.time = t + h; /* the end of this interval: never accumulated */
    fmu->step_discarded = 0;
    return FMU_OK;
}

/* -------------------------------------------------------------------------------------- */
/* values                                                                                   */
/* -------------------------------------------------------------------------------------- */

static const char *type_name(FmuType type) {
    switch (type) {
        case FMU_REAL: return "Real";
        case FMU_INTEGER: return "Integer";
        case FMU_BOOLEAN: return "Boolean";
        case FMU_STRING: return "String";
        case FMU_ENUMERATION: return "Enumeration";
    }
    return "?";
}

/* "Integer", "Enumeration" or "Integer or Enumeration" for a mask of FMU_TYPE_BIT */
static const char *types_name(unsigned types) {
    const unsigned both = FMU_TYPE_BIT(FMU_INTEGER) | FMU_TYPE_BIT(FMU_ENUMERATION);
    int type;
    if ((types & both) == both) return "Integer or Enumeration";
    for (type = FMU_REAL; type <= FMU_ENUMERATION; type++)
        if (types & FMU_TYPE_BIT(type)) return type_name((FmuType)type);
    return "?";
}

static FmuStatus check_get(FmuInstance *fmu, const char *function, const unsigned vr[],
                           size_t nvr, const void *value, unsigned types) {
    size_t i;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        fmu_log(fmu, FMU_ERROR, "%s: vr and value must not be NULL", function);
        return FMU_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARIABLES || !(types & FMU_TYPE_BIT(MODEL_VARIABLES[vr[i]].type))) {
            fmu_log(fmu, FMU_ERROR, "%s: valueReference %u is not of type %s", function, vr[i],
                    types_name(types));
            return FMU_ERROR;
        }
    }
    return FMU_OK;
}

FmuStatus fmu_get_real(FmuInstance *fmu, const char *function, const unsigned vr[], size_t nvr,
                       double value[]) {
    size_t i;
    if (check_get(fmu, function, vr, nvr, value, FMU_TYPE_BIT(FMU_REAL)) != FMU_OK) return FMU_ERROR;
    for (i = 0; i < nvr; i++)
        value[i] = vr[i] == VR_TIME ? fmu->data.time : fmu->data.values.real[vr[i]];
    return FMU_OK;
}

FmuStatus fmu_get_integer(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, int value[], unsigned types) {
    size_t i;
    if (check_get(fmu, function, vr, nvr, value, types) != FMU_OK) return FMU_ERROR;
    for (i = 0; i < nvr; i++) value[i] = fmu->data.values.integer[vr[i]];
    return FMU_OK;
}

FmuStatus fmu_get_boolean(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, int value[]) {
    size_t i;
    if (check_get(fmu, function, vr, nvr, value, FMU_TYPE_BIT(FMU_BOOLEAN)) != FMU_OK) return FMU_ERROR;
    for (i = 0; i < nvr; i++) value[i] = fmu->data.values.integer[vr[i]] != 0;
    return FMU_OK;
}

FmuStatus fmu_get_string(FmuInstance *fmu, const char *function, const unsigned vr[],
                         size_t nvr, const char *value[]) {
    size_t i;
    if (check_get(fmu, function, vr, nvr, value, FMU_TYPE_BIT(FMU_STRING)) != FMU_OK) return FMU_ERROR;
    for (i = 0; i < nvr; i++) value[i] = fmu->data.values.string[vr[i]];
    return FMU_OK;
}

/* Whether vr may be set as type now; logs the reason if not (the Python slave's words). */
static int settable(FmuInstance *fmu, const char *function, unsigned vr, unsigned types) {
    const int initialised = !(fmu->data.mode & (FMU_MODE_INSTANTIATED | FMU_MODE_INITIALIZATION));
    const FmuVariable *var;
    if (vr >= N_VARIABLES) {
        fmu_log(fmu, FMU_ERROR, "%s: #%u (valueReference %u) cannot be set as %s; ignored",
                function, vr, vr, types_name(types));
        return 0;
    }
    var = &MODEL_VARIABLES[vr];
    if (!(types & FMU_TYPE_BIT(var->type)) ||
        !(var->causality == FMU_INPUT || var->causality == FMU_PARAMETER)) {
        fmu_log(fmu, FMU_ERROR, "%s: %s (valueReference %u) cannot be set as %s; ignored",
                function, var->name, vr, types_name(types));
        return 0;
    }
    if (initialised && var->variability == FMU_FIXED) {
        fmu_log(fmu, FMU_ERROR,
                "%s: %s (valueReference %u) is a fixed parameter: set it before initialisation "
                "(or reset the FMU); ignored",
                function, var->name, vr);
        return 0;
    }
    if (initialised && var->variability == FMU_TUNABLE) fmu->data.retune_pending = 1;
    return 1;
}

static FmuStatus check_set(FmuInstance *fmu, const char *function, const unsigned vr[],
                           size_t nvr, const void *value) {
    if (!allowed(fmu, function,
                 FMU_MODE_INSTANTIATED | FMU_MODE_INITIALIZATION | FMU_MODE_STEP))
        return FMU_ERROR;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        fmu_log(fmu, FMU_ERROR, "%s: vr and value must not be NULL", function);
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus fmu_set_real(FmuInstance *fmu, const char *function, const unsigned vr[], size_t nvr,
                       const double value[]) {
    FmuStatus status;
    size_t i;
    if ((status = check_set(fmu, function, vr, nvr, value)) != FMU_OK) return status;
    for (i = 0; i < nvr; i++) {
        if (settable(fmu, function, vr[i], FMU_TYPE_BIT(FMU_REAL)))
            fmu->data.values.real[vr[i]] = value[i];
        else
            status = FMU_ERROR;
    }
    return status;
}

/* Whether value is an item of the Enumeration var; logs the items if not. */
static int is_item(FmuInstance *fmu, const char *function, unsigned vr, int value) {
    const FmuVariable *var = &MODEL_VARIABLES[vr];
    char items[FMU_MESSAGE_SIZE];
    int k;
    if (value >= 1 && value <= var->item_count) return 1;
    items[0] = '\0';
    for (k = 1; k <= var->item_count; k++)
        fmu_append(items, sizeof(items), "%s%d ('%s')", k > 1 ? ", " : "", k, var->items[k - 1]);
    fmu_log(fmu, FMU_ERROR,
            "%s: %s (valueReference %u) is an enumeration: %d is not one of its items %s; ignored",
            function, var->name, vr, value, items);
    return 0;
}

FmuStatus fmu_set_integer(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, const int value[], unsigned types) {
    FmuStatus status;
    size_t i;
    if ((status = check_set(fmu, function, vr, nvr, value)) != FMU_OK) return status;
    for (i = 0; i < nvr; i++) {
        /* an Enumeration's value is checked before settable, which marks a retune */
        if (vr[i] < N_VARIABLES && MODEL_VARIABLES[vr[i]].type == FMU_ENUMERATION &&
            (types & FMU_TYPE_BIT(FMU_ENUMERATION)) && !is_item(fmu, function, vr[i], value[i]))
            status = FMU_ERROR;
        else if (settable(fmu, function, vr[i], types))
            fmu->data.values.integer[vr[i]] = value[i];
        else
            status = FMU_ERROR;
    }
    return status;
}

FmuStatus fmu_set_boolean(FmuInstance *fmu, const char *function, const unsigned vr[],
                          size_t nvr, const int value[]) {
    FmuStatus status;
    size_t i;
    if ((status = check_set(fmu, function, vr, nvr, value)) != FMU_OK) return status;
    for (i = 0; i < nvr; i++) {
        if (settable(fmu, function, vr[i], FMU_TYPE_BIT(FMU_BOOLEAN)))
            fmu->data.values.integer[vr[i]] = value[i] != 0;
        else
            status = FMU_ERROR;
    }
    return status;
}

FmuStatus fmu_set_string(FmuInstance *fmu, const char *function, const unsigned vr[],
                         size_t nvr, const char *const value[]) {
    FmuStatus status;
    size_t i;
    if ((status = check_set(fmu, function, vr, nvr, value)) != FMU_OK) return status;
    for (i = 0; i < nvr; i++) {
        const char *text = value[i] != NULL ? value[i] : "";
        if (settable(fmu, function, vr[i], FMU_TYPE_BIT(FMU_STRING))) {
            snprintf(fmu->data.values.string[vr[i]], FMU_STRING_SIZE, "%s", text);
            fmu->data.values.truncated[vr[i]] = strlen(text) >= FMU_STRING_SIZE;
        } else {
            status = FMU_ERROR;
        }
    }
    return status;
}

/* -------------------------------------------------------------------------------------- */
/* FMU state                                                                                */
/* -------------------------------------------------------------------------------------- */

/*
 * In memory, a state is a copy of FmuData behind a tag: the magic and the address of a
 * constant of this binary, so that a state of another FMU (another binary in the same
 * process) or anything else a host passes is refused, not copied.
 *
 * Serialised (little-endian), format 2:
 *
 *   0   "MTNFMUS1"
 *   8   u32 format (2)
 *   12  u32 CRC-32 (zlib's) of bytes 16 .. end
 *   16  the instantiation token, zero-padded to 48 bytes
 *   64  u64 size of the instance part
 *   72  u64 size of the portable model state
 *   80  the instance part: u8 mode, u8 retune pending, u8 invalid, u8 model flags
 *       (model_state_flags); f64 start time, f64 time; u16 length and the bytes of the
 *       failure message; every variable's value in value-reference order by its type
 *       (Real f64, Integer i32, Boolean u8, String u8 length, u8 truncated, the bytes);
 *       when a retune is pending, the values the model was built from, the same way
 *   ..  the portable model state (model_portable_state: for the controller the bytes of
 *       mtn_fmu.controller.ControllerState.to_bytes(), readable with
 *       ControllerState.from_bytes)
 *
 * Deserialisation trusts nothing: the header, the sizes and the checksum first, then
 * every field (mode, flags and their combinations, finite times, string lengths and
 * bytes, Boolean values), then the model is rebuilt from the state's parameter values
 * and model_load_state checks and loads its portable state. Anything else is refused
 * with the reason; no state is made.
 */

#define STATE_MAGIC 0x4d544e53u /* "MTNS" */
#define SERIAL_MAGIC "MTNFMUS1"
#define SERIAL_FORMAT 2
#define SERIAL_HEADER 80
#define SERIAL_CRC_FROM 16
#define TOKEN_FIELD 48

static const char STATE_OWNER = 0; /* its address marks this binary's states */

typedef struct {
    unsigned magic;
    const void *owner;
    FmuData data;
} FmuState;

static int is_state(const void *state) {
    const FmuState *copy = (const FmuState *)state;
    return copy != NULL && copy->magic == STATE_MAGIC && copy->owner == &STATE_OWNER;
}

FmuStatus fmu_get_state(FmuInstance *fmu, void **state) {
    FmuState *copy;
    if (state == NULL) {
        fmu_log(fmu, FMU_ERROR, "getFMUstate: state must not be NULL");
        return FMU_ERROR;
    }
    copy = (FmuState *)*state;
    if (copy == NULL) {
        copy = (FmuState *)fmu->allocate(1, sizeof(FmuState));
        if (copy == NULL) {
            fmu_log(fmu, FMU_ERROR, "getFMUstate: out of memory");
            return FMU_ERROR;
        }
        memset(copy, 0, sizeof(*copy));
    } else if (!is_state(copy)) {
        fmu_log(fmu, FMU_ERROR, "getFMUstate: not a state of this FMU");
        return FMU_ERROR;
    }
    copy->magic = STATE_MAGIC;
    copy->owner = &STATE_OWNER;
    memcpy(&copy->data, &fmu->data, sizeof(FmuData));
    *state = copy;
    fmu_log(fmu, FMU_OK, "FMU state saved");
    return FMU_OK;
}

FmuStatus fmu_set_state(FmuInstance *fmu, const void *state) {
    const FmuState *copy = (const FmuState *)state;
    if (!is_state(copy)) {
        fmu_log(fmu, FMU_ERROR, "setFMUstate: not a state of this FMU");
        return FMU_ERROR;
    }
    memcpy(&fmu->data, &copy->data, sizeof(FmuData));
    fmu_log(fmu, FMU_OK, "FMU state restored");
    return FMU_OK;
}

FmuStatus fmu_free_state(FmuInstance *fmu, void **state) {
    if (state == NULL || *state == NULL) return FMU_OK;
    if (!is_state(*state)) {
        fmu_log(fmu, FMU_ERROR, "freeFMUstate: not a state of this FMU; not freed");
        return FMU_ERROR;
    }
    ((FmuState *)*state)->magic = 0;
    fmu->release(*state);
    *state = NULL;
    return FMU_OK;
}

/* CRC-32 as zlib.crc32 (reflected polynomial 0xEDB88320), four bits at a time */
static unsigned long crc32_of(const unsigned char *p, size_t n) {
    static const unsigned long nibble[16] = {
        0x00000000UL, 0x1db71064UL, 0x3b6e20c8UL, 0x26d930acUL, 0x76dc4190UL, 0x6b6b51f4UL,
        0x4db26158UL, 0x5005713cUL, 0xedb88320UL, 0xf00f9344UL, 0xd6d6a3e8UL, 0xcb61b38cUL,
        0x9b64c2b0UL, 0x86d3d2d4UL, 0xa00ae278UL, 0xbdbdf21cUL};
    unsigned long crc = 0xffffffffUL;
    size_t i;
    for (i = 0; i < n; i++) {
        crc ^= p[i];
        crc = (crc >> 4) ^ nibble[crc & 15u];
        crc = (crc >> 4) ^ nibble[crc & 15u];
    }
    return ~crc & 0xffffffffUL;
}

/* -- writing -------------------------------------------------------------------------------- */

/* appends to p[0 .. size); with p NULL, or once full, only counts */
typedef struct {
    unsigned char *p;
    size_t size, at;
} Writer;

static void put(Writer *w, const void *bytes, size_t n) {
    if (w->p != NULL && n <= w->size && w->at <= w->size - n) memcpy(w->p + w->at, bytes, n);
    w->at += n;
}

static void put_uint(Writer *w, unsigned long long v, int bytes) {
    unsigned char b[8];
    int i;
    for (i = 0; i < bytes; i++) b[i] = (unsigned char)(v >> (8 * i));
    put(w, b, (size_t)bytes);
}

static void put_f64(Writer *w, double x) {
    unsigned long long bits;
    memcpy(&bits, &x, sizeof(bits));
    put_uint(w, bits, 8);
}

static void put_values(Writer *w, const FmuValues *v) {
    int vr;
    for (vr = 0; vr < N_VARIABLES; vr++) {
        switch (MODEL_VARIABLES[vr].type) {
            case FMU_REAL: put_f64(w, v->real[vr]); break;
            case FMU_INTEGER:
            case FMU_ENUMERATION:
                put_uint(w, (unsigned long long)(unsigned)v->integer[vr], 4);
                break;
            case FMU_BOOLEAN: put_uint(w, v->integer[vr] != 0, 1); break;
            case FMU_STRING: {
                const size_t length = strlen(v->string[vr]); /* < FMU_STRING_SIZE */
                put_uint(w, length, 1);
                put_uint(w, v->truncated[vr] != 0, 1);
                put(w, v->string[vr], length);
                break;
            }
        }
    }
}

static void put_instance(Writer *w, const FmuData *data) {
    const size_t failure = strlen(data->failure); /* < FMU_MESSAGE_SIZE */
    put_uint(w, (unsigned)data->mode, 1);
    put_uint(w, data->retune_pending != 0, 1);
    put_uint(w, data->invalid != 0, 1);
    put_uint(w, model_state_flags(&data->model), 1);
    put_f64(w, data->start_time);
    put_f64(w, data->time);
    put_uint(w, failure, 2);
    put(w, data->failure, failure);
    put_values(w, &data->values);
    if (data->retune_pending) put_values(w, &data->applied);
}

/* the serialised state of data into buffer (if it fits in size); returns its size */
static size_t write_state(const FmuData *data, unsigned char *buffer, size_t size) {
    Writer measure = {NULL, 0, 0};
    Writer w;
    size_t instance, portable, total, token = strlen(INSTANTIATION_TOKEN);
    unsigned long crc;
    put_instance(&measure, data);
    instance = measure.at;
    portable = model_portable_state(&data->model, NULL, 0);
    total = SERIAL_HEADER + instance + portable;
    if (buffer == NULL || size < total) return total;
    w.p = buffer;
    w.size = total;
    w.at = 0;
    put(&w, SERIAL_MAGIC, 8);
    put_uint(&w, SERIAL_FORMAT, 4);
    put_uint(&w, 0, 4); /* the CRC, below */
    memset(buffer + w.at, 0, TOKEN_FIELD);
    memcpy(buffer + w.at, INSTANTIATION_TOKEN, token < TOKEN_FIELD ? token : TOKEN_FIELD);
    w.at += TOKEN_FIELD;
    put_uint(&w, instance, 8);
    put_uint(&w, portable, 8);
    put_instance(&w, data);
    model_portable_state(&data->model, buffer + w.at, portable);
    crc = crc32_of(buffer + SERIAL_CRC_FROM, total - SERIAL_CRC_FROM);
    w.at = 12;
    put_uint(&w, crc, 4);
    return total;
}

size_t fmu_serialized_size(const FmuInstance *fmu, const void *state) {
    const FmuState *copy = (const FmuState *)state;
    (void)fmu;
    if (!is_state(copy)) return 0;
    return write_state(&copy->data, NULL, 0);
}

FmuStatus fmu_serialize(FmuInstance *fmu, const void *state, unsigned char *buffer, size_t size) {
    const FmuState *copy = (const FmuState *)state;
    size_t need;
    if (!is_state(copy)) {
        fmu_log(fmu, FMU_ERROR, "serializeFMUstate: not a state of this FMU");
        return FMU_ERROR;
    }
    if (buffer == NULL) {
        fmu_log(fmu, FMU_ERROR, "serializeFMUstate: serializedState must not be NULL");
        return FMU_ERROR;
    }
    need = write_state(&copy->data, buffer, size);
    if (size < need) {
        fmu_log(fmu, FMU_ERROR, "serializeFMUstate: buffer of %lu bytes, %lu needed",
                (unsigned long)size, (unsigned long)need);
        return FMU_ERROR;
    }
    return FMU_OK;
}

/* -- reading -------------------------------------------------------------------------------- */

/* reads from p[0 .. n); the first problem found is kept in why, and then nothing more */
typedef struct {
    const unsigned char *p;
    size_t n;
    char *why;
    size_t why_size;
} Reader;

static int fail(Reader *r, const char *format, ...) {
    va_list args;
    if (r->why[0] != '\0') return 0;
    va_start(args, format);
    vsnprintf(r->why, r->why_size, format, args);
    va_end(args);
    return 0;
}

static const unsigned char *take(Reader *r, size_t n, const char *what) {
    const unsigned char *at = r->p;
    if (r->why[0] != '\0') return NULL;
    if (r->n < n) {
        fail(r, "it ends inside %s", what);
        return NULL;
    }
    r->p += n;
    r->n -= n;
    return at;
}

static unsigned long long take_uint(Reader *r, int bytes, const char *what) {
    const unsigned char *at = take(r, (size_t)bytes, what);
    unsigned long long v = 0;
    int i;
    if (at == NULL) return 0;
    for (i = bytes - 1; i >= 0; i--) v = (v << 8) | at[i];
    return v;
}

static double take_f64(Reader *r, const char *what) {
    const unsigned long long bits = take_uint(r, 8, what);
    double x;
    memcpy(&x, &bits, sizeof(x));
    return x;
}

static int take_values(Reader *r, FmuValues *v, const char *table) {
    int vr;
    for (vr = 0; vr < N_VARIABLES && r->why[0] == '\0'; vr++) {
        const char *name = MODEL_VARIABLES[vr].name;
        switch (MODEL_VARIABLES[vr].type) {
            case FMU_REAL: v->real[vr] = take_f64(r, name); break;
            case FMU_INTEGER:
            case FMU_ENUMERATION: {
                const unsigned long u = (unsigned long)take_uint(r, 4, name);
                /* two's complement without implementation-defined conversions */
                v->integer[vr] = u <= 0x7fffffffUL ? (int)u : -(int)(0xffffffffUL - u) - 1;
                if (MODEL_VARIABLES[vr].type == FMU_ENUMERATION &&
                    !(v->integer[vr] >= 1 && v->integer[vr] <= MODEL_VARIABLES[vr].item_count))
                    return fail(r, "the %s of Enumeration %s is %d, not one of 1 .. %d", table,
                                name, v->integer[vr], MODEL_VARIABLES[vr].item_count);
                break;
            }
            case FMU_BOOLEAN: {
                const unsigned long long b = take_uint(r, 1, name);
                if (b > 1) return fail(r, "the %s of Boolean %s is %u, not 0 or 1", table, name, (unsigned)b);
                v->integer[vr] = (int)b;
                break;
            }
            case FMU_STRING: {
                const size_t length = (size_t)take_uint(r, 1, name);
                const unsigned long long truncated = take_uint(r, 1, name);
                const unsigned char *text;
                if (length >= FMU_STRING_SIZE)
                    return fail(r, "the %s of String %s has %u bytes, at most %d are kept", table,
                                name, (unsigned)length, FMU_STRING_SIZE - 1);
                if (truncated > 1 || (truncated && length != FMU_STRING_SIZE - 1))
                    return fail(r, "the %s of String %s has a wrong truncation flag", table, name);
                text = take(r, length, name);
                if (text == NULL) return 0;
                if (memchr(text, '\0', length) != NULL)
                    return fail(r, "the %s of String %s contains a NUL byte", table, name);
                memcpy(v->string[vr], text, length);
                v->string[vr][length] = '\0';
                v->truncated[vr] = (unsigned char)truncated;
                break;
            }
        }
    }
    return r->why[0] == '\0';
}

static int is_mode(unsigned long long mode) {
    return mode == FMU_MODE_INSTANTIATED || mode == FMU_MODE_INITIALIZATION ||
           mode == FMU_MODE_STEP || mode == FMU_MODE_TERMINATED || mode == FMU_MODE_ERROR;
}

/* The instance part and the portable state into data (which the caller owns and drops
   on failure); 0 with the reason in r->why if they are not a state this FMU can have. */
static int read_state(Reader *r, const unsigned char *portable, size_t portable_size,
                      FmuData *data) {
    unsigned long long mode, retune, invalid, flags, failure;
    const unsigned char *text;
    char reason[FMU_MESSAGE_SIZE];
    FmuStatus status;
    reset_data(data);
    mode = take_uint(r, 1, "the mode");
    retune = take_uint(r, 1, "the flags");
    invalid = take_uint(r, 1, "the flags");
    flags = take_uint(r, 1, "the flags");
    data->start_time = take_f64(r, "the start time");
    data->time = take_f64(r, "the time");
    failure = take_uint(r, 2, "the failure message");
    if (r->why[0] != '\0') return 0;
    if (failure >= FMU_MESSAGE_SIZE)
        return fail(r, "a failure message of %u bytes (at most %d)", (unsigned)failure,
                    FMU_MESSAGE_SIZE - 1);
    text = take(r, (size_t)failure, "the failure message");
    if (text == NULL) return 0;
    if (memchr(text, '\0', (size_t)failure) != NULL)
        return fail(r, "the failure message contains a NUL byte");
    memcpy(data->failure, text, (size_t)failure);
    data->failure[failure] = '\0';
    if (!is_mode(mode)) return fail(r, "the mode %u is not one of the FMU's", (unsigned)mode);
    if (retune > 1 || invalid > 1) return fail(r, "a flag is neither 0 nor 1");
    data->mode = (FmuMode)mode;
    data->retune_pending = (int)retune;
    data->invalid = (int)invalid;
    /* only a failed exitInitializationMode leads to the error mode; a retune is pending
       only between initialisation and the next step */
    if (invalid != (mode == FMU_MODE_ERROR))
        return fail(r, "the invalid-parameters flag does not match the mode %s",
                    mode_name(data->mode));
    if (retune && !(mode == FMU_MODE_STEP || mode == FMU_MODE_TERMINATED))
        return fail(r, "a retune is pending in the mode %s", mode_name(data->mode));
    if (!(isfinite(data->start_time) && isfinite(data->time)))
        return fail(r, "the start time or the time is not finite");
    if (!take_values(r, &data->values, "value")) return 0;
    if (retune) {
        if (!take_values(r, &data->applied, "applied value")) return 0;
    } else {
        data->applied = data->values;
    }
    if (r->n != 0) return fail(r, "%lu more bytes than the values take", (unsigned long)r->n);
    if (mode == FMU_MODE_STEP || mode == FMU_MODE_TERMINATED) {
        /* the model as it was built (with the values it was built from), then its state */
        FmuValues scratch = data->applied;
        reason[0] = '\0';
        status = model_initialize(&data->model, &scratch, reason, sizeof(reason));
        if (status > FMU_WARNING) return fail(r, "its parameters are invalid: %s", reason);
        reason[0] = '\0';
        status = model_load_state(&data->model, portable, portable_size, (unsigned)flags, reason,
                                  sizeof(reason));
        if (status > FMU_WARNING) return fail(r, "%s", reason);
    } else {
        /* not built yet: the model state is the fresh one */
        unsigned char fresh[64];
        const size_t need = model_portable_state(&data->model, fresh, sizeof(fresh));
        if (flags != 0 || need > sizeof(fresh) || need != portable_size ||
            memcmp(fresh, portable, need) != 0)
            return fail(r, "the model state of an instance in the mode %s is not the initial one",
                        mode_name(data->mode));
    }
    return 1;
}

FmuStatus fmu_deserialize(FmuInstance *fmu, const unsigned char *buffer, size_t size,
                          void **state) {
    char token[TOKEN_FIELD + 1], why[FMU_MESSAGE_SIZE];
    FmuState *copy;
    Reader r;
    unsigned long long format, stored_crc, instance, portable;
    if (state == NULL) {
        fmu_log(fmu, FMU_ERROR, "deSerializeFMUstate: state must not be NULL");
        return FMU_ERROR;
    }
    if (buffer == NULL || size < SERIAL_HEADER || memcmp(buffer, SERIAL_MAGIC, 8) != 0) {
        fmu_log(fmu, FMU_ERROR, "deSerializeFMUstate: not a serialised state of this FMU");
        return FMU_ERROR;
    }
    r.p = buffer + 8;
    r.n = SERIAL_HEADER - 8;
    why[0] = '\0';
    r.why = why;
    r.why_size = sizeof(why);
    format = take_uint(&r, 4, "the header");
    stored_crc = take_uint(&r, 4, "the header");
    memcpy(token, buffer + 16, TOKEN_FIELD);
    token[TOKEN_FIELD] = '\0';
    r.p = buffer + 64;
    r.n = SERIAL_HEADER - 64;
    instance = take_uint(&r, 8, "the header");
    portable = take_uint(&r, 8, "the header");
    if (format != SERIAL_FORMAT || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        fmu_log(fmu, FMU_ERROR,
                "deSerializeFMUstate: the state was serialised by another build of %s",
                MODEL_IDENTIFIER_STRING);
        return FMU_ERROR;
    }
    if (instance > size - SERIAL_HEADER || portable != size - SERIAL_HEADER - instance) {
        fmu_log(fmu, FMU_ERROR,
                "deSerializeFMUstate: the serialised state is truncated or extended (%lu bytes, "
                "not what its header says)",
                (unsigned long)size);
        return FMU_ERROR;
    }
    if (crc32_of(buffer + SERIAL_CRC_FROM, size - SERIAL_CRC_FROM) != stored_crc) {
        fmu_log(fmu, FMU_ERROR,
                "deSerializeFMUstate: the serialised state is corrupt (its CRC-32 does not match)");
        return FMU_ERROR;
    }
    copy = (FmuState *)fmu->allocate(1, sizeof(FmuState));
    if (copy == NULL) {
        fmu_log(fmu, FMU_ERROR, "deSerializeFMUstate: out of memory");
        return FMU_ERROR;
    }
    memset(copy, 0, sizeof(*copy));
    r.p = buffer + SERIAL_HEADER;
    r.n = (size_t)instance;
    if (!read_state(&r, buffer + SERIAL_HEADER + instance, (size_t)portable, &copy->data)) {
        fmu->release(copy);
        fmu_log(fmu, FMU_ERROR, "deSerializeFMUstate: not a valid state of %s: %s",
                MODEL_IDENTIFIER_STRING, why);
        return FMU_ERROR;
    }
    copy->magic = STATE_MAGIC;
    copy->owner = &STATE_OWNER;
    *state = copy;
    fmu_log(fmu, FMU_OK, "FMU state deserialised");
    return FMU_OK;
}

FmuStatus fmu_unsupported(FmuInstance *fmu, const char *function, const char *reason) {
    if (fmu != NULL) fmu_log(fmu, FMU_ERROR, "%s is not supported: %s", function, reason);
    return FMU_ERROR;
}
