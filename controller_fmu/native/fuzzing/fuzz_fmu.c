/*
 * libFuzzer harness for the native FMUs: one binary per model (controller or plant) and FMI
 * version (-DFUZZ_FMI_VERSION=2 or 3), linked with the FMU's own sources and built with
 * -fsanitize=fuzzer,address,undefined by controller_fmu/native/fuzz.py.
 *
 * The input is a program: the first bytes choose how the instance is made (its name, the
 * GUID / instantiation token, the resource location, logging), then each opcode byte calls
 * one exported function with arguments read from the bytes that follow: values of every
 * type (hostile doubles, strings of any length and byte, NULL arrays, value references in
 * and out of range, nvr against nValues), life-cycle calls in any order, steps of any
 * size, FMU states got, set, freed, serialised, corrupted (with the checksum fixed up or
 * not, so that both the envelope and the body checks are reached) and deserialised, and
 * allocation failures. Everything is released at the end, so LeakSanitizer sees leaks.
 *
 * Besides the sanitisers' reports, the harness checks two properties and traps when they
 * fail: a state the FMU serialised deserialises again and serialises to the same bytes,
 * and every function returns a valid status.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_types.h"

#if FUZZ_FMI_VERSION == 2
#include "fmi2Functions.h"
/* the functions of the same use and arguments in both versions */
#define FMI_(name) fmi2##name
#define GET_STATE fmi2GetFMUstate
#define SET_STATE fmi2SetFMUstate
#define FREE_STATE fmi2FreeFMUstate
#define STATE_SIZE fmi2SerializedFMUstateSize
#elif FUZZ_FMI_VERSION == 3
#include "fmi3Functions.h"
#define FMI_(name) fmi3##name
#define GET_STATE fmi3GetFMUState
#define SET_STATE fmi3SetFMUState
#define FREE_STATE fmi3FreeFMUState
#define STATE_SIZE fmi3SerializedFMUStateSize
#else
#error "define FUZZ_FMI_VERSION as 2 or 3"
#endif

#define MAX_ARRAY 12    /* value references per get/set call */
#define MAX_STATES 3    /* FMU states held at once */
#define MAX_OPS 200     /* calls per input */
#define MAX_STRING 4096 /* longest string argument */

/* byte layout of a serialised state (fmu.c): CRC-32 at 12, over bytes 16 .. end */
#define SERIAL_CRC_AT 12
#define SERIAL_CRC_FROM 16

/* -- reading the input -------------------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    size_t n;
} Input;

static uint8_t u8(Input *in) {
    if (in->n == 0) return 0;
    in->n--;
    return *in->p++;
}

static uint32_t u32(Input *in) {
    uint32_t v = 0;
    int i;
    for (i = 0; i < 4; i++) v = (v << 8) | u8(in);
    return v;
}

static double raw_double(Input *in) {
    uint64_t bits = 0;
    double x;
    int i;
    for (i = 0; i < 8; i++) bits = (bits << 8) | u8(in);
    memcpy(&x, &bits, sizeof(x));
    return x;
}

static const double INTERESTING[] = {
    0.0,      -0.0,     1.0,     -1.0,    1e-4,    2e-4,     5e-4,  1e-3,    0.5,
    1e300,    -1e300,   1e-300,  5e-324,  DBL_MAX, -DBL_MAX, 1e308, 1.5e-4, -1e-4,
    0.1,      9.007199254740992e15,     1.8446744073709552e19,  3.0,   400.0, 1e9,
    0.005,    1e-7,     2.0,     -600.0,  4e-13,   40.0,     1e18,  -1e18};

/* a double: often one of the interesting values, a small multiple of 1e-4, or raw bits */
static double any_double(Input *in) {
    const uint8_t how = u8(in);
    switch (how % 6) {
        case 0: return INTERESTING[u8(in) % (sizeof(INTERESTING) / sizeof(INTERESTING[0]))];
        case 1: return (double)(u8(in) % 16 + 1) * 1e-4;
        case 2: return raw_double(in);
        case 3: return (how & 0x80) ? NAN : ((how & 0x40) ? INFINITY : -INFINITY);
        case 4: return (double)(int8_t)u8(in) * 0.25;
        default: return (double)(u8(in)) * 1e-5;
    }
}

static int32_t any_int(Input *in) {
    const uint8_t how = u8(in);
    switch (how % 4) {
        case 0: return (int32_t)(u8(in) % 10) - 1;
        case 1: return (int32_t)u32(in);
        case 2: return (how & 0x80) ? INT32_MAX : INT32_MIN;
        default: return (int32_t)(int8_t)u8(in);
    }
}

static const char *const WORDS[] = {"error",       "output",         "filter",   "external",
                                    "measurement", "reference",      "rest",     "zero",
                                    "differentiator", "gradient",    "least_squares", "",
                                    "%s%n%x",      "\xff\xfe\x80",   "a'b\"c\\", "logEvents",
                                    "logStatusWarning", "logStatusDiscard", "logStatusError",
                                    "logStatusFatal", "logAll"};
#define N_WORDS (sizeof(WORDS) / sizeof(WORDS[0]))

/* a string (NULL, a known word, or bytes of any value and length up to MAX_STRING) into
   buf, which holds MAX_STRING + 1 bytes */
static const char *any_string(Input *in, char *buf) {
    const uint8_t how = u8(in);
    size_t length, i;
    switch (how % 4) {
        case 0: return NULL;
        case 1: return WORDS[u8(in) % N_WORDS];
        case 2:
            length = u8(in) % 80;
            break;
        default:
            length = ((size_t)u8(in) << 8 | u8(in)) % (MAX_STRING + 1);
            break;
    }
    /* the bytes repeat the input's next few, so that long strings cost little input */
    {
        uint8_t pattern[8];
        const size_t period = (size_t)(u8(in) % 8) + 1;
        for (i = 0; i < period; i++) pattern[i] = u8(in);
        for (i = 0; i < length; i++) {
            const uint8_t c = pattern[i % period];
            buf[i] = (char)(c == 0 ? 'x' : c);
        }
    }
    buf[length] = '\0';
    return buf;
}

/* -- the variable table, by type ------------------------------------------------------------ */

#define N_TYPES 5 /* FMU_REAL .. FMU_ENUMERATION */
static unsigned of_type[N_TYPES][N_VARIABLES];
static size_t count_of_type[N_TYPES];

static void index_table(void) {
    size_t vr;
    if (count_of_type[0] + count_of_type[1] + count_of_type[2] + count_of_type[3] +
            count_of_type[4] > 0)
        return;
    for (vr = 0; vr < N_VARIABLES; vr++) {
        const FmuType t = MODEL_VARIABLES[vr].type;
        of_type[t][count_of_type[t]++] = (unsigned)vr;
    }
}

/* a value reference: mostly one of the given type, sometimes any or out of range */
static unsigned any_vr(Input *in, FmuType type) {
    const uint8_t how = u8(in);
    if (how < 200 && count_of_type[type] > 0) return of_type[type][u8(in) % count_of_type[type]];
    if (how < 230) return (unsigned)(u8(in) % N_VARIABLES);
    if (how < 250) return (unsigned)N_VARIABLES + u8(in) % 4;
    return u32(in);
}

/* -- host callbacks ----------------------------------------------------------------------- */

static long allocations_left = -1; /* >= 0: fail when it reaches 0 */
static size_t log_bytes;

#if FUZZ_FMI_VERSION == 2
/* the FMI 2.0 host allocates for the FMU: it may run out (FMI 3.0 FMUs allocate alone) */
static void *allocate(size_t count, size_t size) {
    if (allocations_left == 0) return NULL;
    if (allocations_left > 0) allocations_left--;
    return calloc(count, size);
}
#endif

static void check_status(int status) {
    if (status < 0 || status > 4) __builtin_trap();
}

static void check_message(const char *category, const char *message) {
    if (category == NULL || message == NULL) __builtin_trap();
    log_bytes += strlen(category) + strlen(message);
}

#if FUZZ_FMI_VERSION == 2

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char text[8192];
    va_list args;
    (void)env;
    if (name == NULL) __builtin_trap();
    check_status((int)status);
    check_message(category, message);
    /* the FMI 2.0 logger formats the message as printf does: it must be safe to */
    va_start(args, message);
    vsnprintf(text, sizeof(text), message, args);
    va_end(args);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, allocate, free, NULL, NULL};
typedef fmi2Component Instance;
typedef fmi2FMUstate State;

#else

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    check_status((int)status);
    check_message(category, message);
}

typedef fmi3Instance Instance;
typedef fmi3FMUState State;

#endif

/* -- the program ---------------------------------------------------------------------------- */

enum {
    OP_SETUP,
    OP_ENTER_INIT,
    OP_EXIT_INIT,
    OP_SET_REAL,
    OP_SET_INTEGER,
    OP_SET_BOOLEAN,
    OP_SET_STRING,
    OP_GET,
    OP_STEP,
    OP_RUN,
    OP_GET_STATE,
    OP_SET_STATE,
    OP_FREE_STATE,
    OP_SERIALIZE,
    OP_DESERIALIZE_RAW,
    OP_RESET,
    OP_TERMINATE,
    OP_DEBUG_LOGGING,
    OP_OTHER,
    OP_REINSTANTIATE,
    OP_FAIL_ALLOCATION,
    N_OPS
};

typedef struct {
    Instance instance;
    State states[MAX_STATES];
    char name[MAX_STRING + 1], text[MAX_STRING + 1], token[MAX_STRING + 1];
    char strings[MAX_ARRAY][MAX_STRING + 1];
} Host;

static Host host; /* large: static, reset per input */

static uint32_t crc32_of(const uint8_t *p, size_t n) {
    uint32_t crc = 0xffffffffu;
    size_t i;
    int k;
    for (i = 0; i < n; i++) {
        crc ^= p[i];
        for (k = 0; k < 8; k++) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static void instantiate(Input *in) {
    const uint8_t how = u8(in);
    const char *name = (how & 1) ? any_string(in, host.name) : "fuzz";
    const char *token = INSTANTIATION_TOKEN;
    const char *resources = (how & 4) ? any_string(in, host.text) : "file:///tmp/resources";
    const int logging = (how & 8) != 0;
    if (how & 2) { /* a wrong or odd token */
        token = any_string(in, host.token);
    }
#if FUZZ_FMI_VERSION == 2
    host.instance = fmi2Instantiate(name, (how & 16) ? fmi2ModelExchange : fmi2CoSimulation,
                                    token, resources, &CALLBACKS, fmi2False, logging);
#else
    if (how & 16)
        host.instance = fmi3InstantiateModelExchange(name, token, resources, fmi3False, logging,
                                                     NULL, logger);
    else
        host.instance = fmi3InstantiateCoSimulation(
            name, token, resources, fmi3False, logging, (how & 32) != 0, (how & 64) != 0, NULL,
            0, NULL, (how & 128) ? NULL : logger, NULL);
#endif
}

static void free_states(void) {
    int i;
    for (i = 0; i < MAX_STATES; i++) {
        if (host.states[i] == NULL) continue;
        check_status(FREE_STATE(host.instance, &host.states[i]));
        if (host.states[i] != NULL) __builtin_trap(); /* freed means NULL afterwards */
    }
}

static void free_instance(void) {
    free_states();
    FMI_(FreeInstance)(host.instance);
    host.instance = NULL;
}

/* value references and a count; NULL arrays sometimes */
static size_t value_references(Input *in, FmuType type, unsigned vr[MAX_ARRAY],
                               const unsigned **vr_arg) {
    const uint8_t how = u8(in);
    const size_t nvr = how % (MAX_ARRAY + 1);
    size_t i;
    for (i = 0; i < nvr; i++) vr[i] = any_vr(in, type);
    *vr_arg = (how & 0x80) && (how & 0x40) ? NULL : vr;
    return nvr;
}

#if FUZZ_FMI_VERSION == 3
/* nValues for FMI 3.0: mostly nvr */
static size_t n_values(Input *in, size_t nvr) {
    const uint8_t how = u8(in);
    return how < 220 ? nvr : (size_t)(how % (MAX_ARRAY + 1));
}
#endif

static void op_set(Input *in, FmuType type) {
    unsigned vr[MAX_ARRAY];
    const unsigned *vrp;
    double reals[MAX_ARRAY];
    int32_t ints[MAX_ARRAY];
    const char *strings[MAX_ARRAY];
    const size_t nvr = value_references(in, type, vr, &vrp);
    const int null_values = (u8(in) % 16) == 0;
    size_t i;
    for (i = 0; i < nvr; i++) {
        reals[i] = any_double(in);
        ints[i] = any_int(in);
        strings[i] = any_string(in, host.strings[i]);
    }
#if FUZZ_FMI_VERSION == 2
    {
        fmi2Boolean bools[MAX_ARRAY];
        for (i = 0; i < nvr; i++) bools[i] = ints[i];
        switch (type) {
            case FMU_REAL: check_status(fmi2SetReal(host.instance, vrp, nvr, null_values ? NULL : reals)); break;
            case FMU_INTEGER: check_status(fmi2SetInteger(host.instance, vrp, nvr, null_values ? NULL : ints)); break;
            case FMU_BOOLEAN: check_status(fmi2SetBoolean(host.instance, vrp, nvr, null_values ? NULL : bools)); break;
            case FMU_STRING: check_status(fmi2SetString(host.instance, vrp, nvr, null_values ? NULL : strings)); break;
            case FMU_ENUMERATION: check_status(fmi2SetInteger(host.instance, vrp, nvr, null_values ? NULL : ints)); break;
        }
    }
#else
    {
        fmi3Boolean bools[MAX_ARRAY];
        const size_t nv = n_values(in, nvr);
        for (i = 0; i < nvr; i++) bools[i] = ints[i] & 1;
        switch (type) {
            case FMU_REAL: check_status(fmi3SetFloat64(host.instance, vrp, nvr, null_values ? NULL : reals, nv)); break;
            case FMU_INTEGER: check_status(fmi3SetInt32(host.instance, vrp, nvr, null_values ? NULL : ints, nv)); break;
            case FMU_BOOLEAN: check_status(fmi3SetBoolean(host.instance, vrp, nvr, null_values ? NULL : bools, nv)); break;
            case FMU_STRING: check_status(fmi3SetString(host.instance, vrp, nvr, null_values ? NULL : strings, nv)); break;
            case FMU_ENUMERATION: {
                fmi3Int64 longs[MAX_ARRAY];
                for (i = 0; i < nvr; i++) longs[i] = (fmi3Int64)ints[i] * (ints[i] & 1 ? 1 : 65537);
                check_status(fmi3SetInt64(host.instance, vrp, nvr, null_values ? NULL : longs, nv));
                break;
            }
        }
        /* the types the model has none of */
        if (u8(in) % 8 == 0) {
            uint8_t bytes[MAX_ARRAY * 8];
            memset(bytes, 0, sizeof(bytes));
            check_status(fmi3SetInt8(host.instance, vrp, nvr, (const fmi3Int8 *)bytes, nv));
            check_status(fmi3SetUInt64(host.instance, vrp, nvr, (const fmi3UInt64 *)bytes, nv));
            check_status(fmi3SetFloat32(host.instance, vrp, nvr, (const fmi3Float32 *)bytes, nv));
        }
    }
#endif
}

static void op_get(Input *in) {
    const FmuType type = (FmuType)(u8(in) % N_TYPES);
    unsigned vr[MAX_ARRAY];
    const unsigned *vrp;
    const size_t nvr = value_references(in, type, vr, &vrp);
    const int null_values = (u8(in) % 16) == 0;
    double reals[MAX_ARRAY];
    int32_t ints[MAX_ARRAY];
    const char *strings[MAX_ARRAY];
    size_t i;
#if FUZZ_FMI_VERSION == 2
    fmi2Boolean bools[MAX_ARRAY];
    int status = fmi2OK;
    switch (type) {
        case FMU_REAL: status = fmi2GetReal(host.instance, vrp, nvr, null_values ? NULL : reals); break;
        case FMU_INTEGER: status = fmi2GetInteger(host.instance, vrp, nvr, null_values ? NULL : ints); break;
        case FMU_BOOLEAN: status = fmi2GetBoolean(host.instance, vrp, nvr, null_values ? NULL : bools); break;
        case FMU_STRING: status = fmi2GetString(host.instance, vrp, nvr, null_values ? NULL : strings); break;
        case FMU_ENUMERATION: status = fmi2GetInteger(host.instance, vrp, nvr, null_values ? NULL : ints); break;
    }
#else
    fmi3Boolean bools[MAX_ARRAY];
    const size_t nv = n_values(in, nvr);
    int status = fmi3OK;
    switch (type) {
        case FMU_REAL: status = fmi3GetFloat64(host.instance, vrp, nvr, null_values ? NULL : reals, nv); break;
        case FMU_INTEGER: status = fmi3GetInt32(host.instance, vrp, nvr, null_values ? NULL : ints, nv); break;
        case FMU_BOOLEAN: status = fmi3GetBoolean(host.instance, vrp, nvr, null_values ? NULL : bools, nv); break;
        case FMU_STRING: status = fmi3GetString(host.instance, vrp, nvr, null_values ? NULL : strings, nv); break;
        case FMU_ENUMERATION: {
            fmi3Int64 longs[MAX_ARRAY];
            status = fmi3GetInt64(host.instance, vrp, nvr, null_values ? NULL : longs, nv);
            break;
        }
    }
    if (u8(in) % 8 == 0) {
        uint8_t bytes[MAX_ARRAY * 8];
        size_t sizes[MAX_ARRAY];
        fmi3Binary binaries[MAX_ARRAY];
        check_status(fmi3GetUInt16(host.instance, vrp, nvr, (fmi3UInt16 *)bytes, nv));
        check_status(fmi3GetInt64(host.instance, vrp, nvr, (fmi3Int64 *)bytes, nv));
        check_status(fmi3GetBinary(host.instance, vrp, nvr, sizes, binaries, nv));
    }
#endif
    check_status(status);
    /* what an OK get returns is readable: touch every byte of it */
    if (status == 0 && !null_values && vrp != NULL) {
        for (i = 0; i < nvr; i++) {
            if (type == FMU_STRING) {
                if (strings[i] == NULL) __builtin_trap();
                log_bytes += strlen(strings[i]);
            } else if (type == FMU_REAL) {
                log_bytes += reals[i] != reals[i];
            }
        }
    }
}

static int do_step(double t, double h) {
#if FUZZ_FMI_VERSION == 2
    return fmi2DoStep(host.instance, t, h, fmi2True);
#else
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = 0.0;
    return fmi3DoStep(host.instance, t, h, fmi3True, &event, &terminate, &early, &last);
#endif
}

static void set_inputs(double y, double r) {
    /* both models' first input is VR 0; the controller's y_ref is VR 1 */
    unsigned vr[2] = {0, 1};
    double v[2];
    v[0] = y;
    v[1] = r;
#if FUZZ_FMI_VERSION == 2
    check_status(fmi2SetReal(host.instance, vr, MODEL_VARIABLES[1].causality == FMU_INPUT ? 2 : 1, v));
#else
    const size_t n = MODEL_VARIABLES[1].causality == FMU_INPUT ? 2 : 1;
    check_status(fmi3SetFloat64(host.instance, vr, n, v, n));
#endif
}

/* k ordinary steps of 1e-4 (the default sample time) with inputs near a set point */
static void op_run(Input *in, double *t) {
    const int k = u8(in) % 48 + 1;
    const double y0 = any_double(in), amplitude = (double)(u8(in) % 8) * 1e-3;
    int i;
    for (i = 0; i < k; i++) {
        set_inputs(y0 + amplitude * sin((double)i), 1.0);
        check_status(do_step(*t, 1e-4));
        *t += 1e-4;
    }
}

static State *state_slot(Input *in) { return &host.states[u8(in) % MAX_STATES]; }

static void op_get_state(Input *in) {
    State *slot = state_slot(in);
    check_status(GET_STATE(host.instance, slot));
}

static void op_set_state(Input *in) {
    State *slot = state_slot(in);
    check_status(SET_STATE(host.instance, *slot));
}

static void op_free_state(Input *in) {
    State *slot = state_slot(in);
    check_status(FREE_STATE(host.instance, slot));
}

static int serialized_size(State state, size_t *size) {
    return STATE_SIZE(host.instance, state, size);
}

static int serialize(State state, uint8_t *buffer, size_t size) {
#if FUZZ_FMI_VERSION == 2
    return fmi2SerializeFMUstate(host.instance, state, (fmi2Byte *)buffer, size);
#else
    return fmi3SerializeFMUState(host.instance, state, buffer, size);
#endif
}

static int deserialize(const uint8_t *buffer, size_t size, State *state) {
#if FUZZ_FMI_VERSION == 2
    return fmi2DeSerializeFMUstate(host.instance, (const fmi2Byte *)buffer, size, state);
#else
    return fmi3DeserializeFMUState(host.instance, buffer, size, state);
#endif
}

/* serialise a held state; check the round trip; then corrupt a copy (truncate, extend,
   flip bytes, overwrite a field) and deserialise it into a slot */
static void op_serialize(Input *in) {
    State *slot = state_slot(in), *target = state_slot(in);
    const uint8_t how = u8(in);
    size_t size = 0, cut, i;
    uint8_t *bytes, *again;
    int status;
    if (*slot == NULL) return;
    status = serialized_size(*slot, &size);
    check_status(status);
    if (status != 0 || size == 0 || size > (1u << 24)) return;
    bytes = (uint8_t *)malloc(size + 64);
    again = (uint8_t *)malloc(size + 64);
    if (bytes == NULL || again == NULL) __builtin_trap();
    status = serialize(*slot, bytes, size);
    check_status(status);
    if (status == 0 && allocations_left < 0) {
        /* the round trip: deserialise and serialise again, the same bytes */
        State copy = NULL;
        size_t size2 = 0;
        if (deserialize(bytes, size, &copy) != 0 || copy == NULL) __builtin_trap();
        if (serialized_size(copy, &size2) != 0 || size2 != size) __builtin_trap();
        if (serialize(copy, again, size2) != 0 || memcmp(bytes, again, size) != 0) __builtin_trap();
        FREE_STATE(host.instance, &copy);
    }
    if (status != 0) {
        free(bytes);
        free(again);
        return;
    }
    /* the corruption */
    cut = size;
    switch ((how & 0x1f) % 5) { /* bits 5..7 are flags */
        case 0: cut = (size_t)u32(in) % size; break;            /* truncated */
        case 1:                                                 /* extended */
            cut = size + u8(in) % 64;
            for (i = size; i < cut; i++) bytes[i] = u8(in);
            break;
        case 2: {                                                /* bytes flipped */
            const int flips = u8(in) % 8 + 1;
            int f;
            for (f = 0; f < flips; f++) bytes[u32(in) % size] ^= (uint8_t)(u8(in) | 1);
            break;
        }
        case 3: {                                                /* a field overwritten */
            const size_t at = u32(in) % size;
            const size_t width = (size_t)(u8(in) % 8) + 1;
            for (i = at; i < at + width && i < size; i++) bytes[i] = u8(in);
            break;
        }
        default: break;                                          /* intact */
    }
    /* with the checksum made right again, the checks of the body are what stand */
    if ((how & 0x80) && cut > SERIAL_CRC_FROM) {
        const uint32_t crc = crc32_of(bytes + SERIAL_CRC_FROM, cut - SERIAL_CRC_FROM);
        for (i = 0; i < 4; i++) bytes[SERIAL_CRC_AT + i] = (uint8_t)(crc >> (8 * i));
    }
    if (*target != NULL) {
        check_status(FREE_STATE(host.instance, target));
    }
    status = deserialize((how & 0x40) ? NULL : bytes, cut, target);
    check_status(status);
    if (status != 0 && *target != NULL) __builtin_trap(); /* refused: no state made */
    free(bytes);
    free(again);
    if (status == 0 && (how & 0x20)) { /* accepted: use it as a host would */
        double t = 0.0;
#if FUZZ_FMI_VERSION == 2
        check_status(fmi2SetFMUstate(host.instance, *target));
        check_status(fmi2GetRealStatus(host.instance, fmi2LastSuccessfulTime, &t));
#else
        check_status(fmi3SetFMUState(host.instance, *target));
#endif
        op_run(in, &t);
    }
}

static void op_deserialize_raw(Input *in) {
    State *target = state_slot(in);
    const size_t size = in->n < 256 ? in->n : (size_t)u8(in) + 1;
    uint8_t buffer[512];
    size_t i;
    int status;
    for (i = 0; i < size && i < sizeof(buffer); i++) buffer[i] = u8(in);
    if (*target != NULL) {
        check_status(FREE_STATE(host.instance, target));
    }
    status = deserialize(buffer, i, target);
    check_status(status);
    if (status != 0 && *target != NULL) __builtin_trap();
}

static void op_debug_logging(Input *in) {
    const char *categories[6];
    const size_t n = u8(in) % 7;
    const int on = u8(in) & 1;
    size_t i;
    for (i = 0; i < n && i < 6; i++) categories[i] = any_string(in, host.strings[i]);
    check_status(FMI_(SetDebugLogging)(host.instance, on, n, (u8(in) % 8) ? categories : NULL));
}

/* the rest of the API: status queries, unsupported functions, with NULL or odd arguments */
static void op_other(Input *in) {
    const uint8_t which = u8(in);
    const int null_args = which & 0x80;
#if FUZZ_FMI_VERSION == 2
    fmi2Real real = 0.0;
    fmi2Integer integer = 0;
    fmi2Boolean boolean = 0;
    fmi2Status status_value = fmi2OK;
    fmi2String text = NULL;
    fmi2ValueReference vr = 0;
    fmi2Integer order = 1;
    fmi2Real value = 0.0;
    switch (which % 10) {
        case 0: check_status(fmi2GetRealStatus(host.instance, (fmi2StatusKind)(u8(in) % 5), null_args ? NULL : &real)); break;
        case 1: check_status(fmi2GetBooleanStatus(host.instance, (fmi2StatusKind)(u8(in) % 5), null_args ? NULL : &boolean)); break;
        case 2: check_status(fmi2GetIntegerStatus(host.instance, (fmi2StatusKind)(u8(in) % 5), null_args ? NULL : &integer)); break;
        case 3: check_status(fmi2GetStringStatus(host.instance, (fmi2StatusKind)(u8(in) % 5), null_args ? NULL : &text)); break;
        case 4: check_status(fmi2GetStatus(host.instance, (fmi2StatusKind)(u8(in) % 5), null_args ? NULL : &status_value)); break;
        case 5: check_status(fmi2CancelStep(host.instance)); break;
        case 6: check_status(fmi2SetRealInputDerivatives(host.instance, &vr, 1, &order, &value)); break;
        case 7: check_status(fmi2GetRealOutputDerivatives(host.instance, &vr, 1, &order, &value)); break;
        case 8: check_status(fmi2GetDirectionalDerivative(host.instance, &vr, 1, &vr, 1, &value, &value)); break;
        default: {
            size_t size = 0;
            check_status(fmi2SerializedFMUstateSize(host.instance, NULL, null_args ? NULL : &size));
            check_status(fmi2SerializeFMUstate(host.instance, NULL, NULL, 0));
            check_status(fmi2SetFMUstate(host.instance, NULL));
            check_status(fmi2GetFMUstate(host.instance, NULL));
            if (fmi2GetTypesPlatform() == NULL || fmi2GetVersion() == NULL) __builtin_trap();
            break;
        }
    }
#else
    size_t count = 0;
    fmi3Boolean flag = fmi3False;
    fmi3Float64 x = 0.0;
    fmi3ValueReference vr = 0;
    switch (which % 10) {
        case 0: check_status(fmi3GetNumberOfEventIndicators(host.instance, null_args ? NULL : &count)); break;
        case 1: check_status(fmi3GetNumberOfContinuousStates(host.instance, null_args ? NULL : &count)); break;
        case 2: check_status(fmi3EnterStepMode(host.instance)); break;
        case 3: check_status(fmi3EnterEventMode(host.instance)); break;
        case 4: check_status(fmi3UpdateDiscreteStates(host.instance, &flag, &flag, &flag, &flag, &flag, &x)); break;
        case 5: check_status(fmi3GetDirectionalDerivative(host.instance, &vr, 1, &vr, 1, &x, 1, &x, 1)); break;
        case 6: check_status(fmi3EnterConfigurationMode(host.instance)); break;
        case 7: check_status(fmi3GetClock(host.instance, &vr, null_args ? 0 : 1, &flag)); break;
        case 8: {
            const double t = any_double(in), h = any_double(in);
            check_status(fmi3DoStep(host.instance, t, h, fmi3False, NULL, NULL, NULL, NULL));
            break;
        }
        default: {
            size_t size = 0;
            check_status(fmi3SerializedFMUStateSize(host.instance, NULL, null_args ? NULL : &size));
            check_status(fmi3SerializeFMUState(host.instance, NULL, NULL, 0));
            check_status(fmi3SetFMUState(host.instance, NULL));
            check_status(fmi3GetFMUState(host.instance, NULL));
            if (fmi3GetVersion() == NULL) __builtin_trap();
            break;
        }
    }
#endif
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    Input in;
    double t = 0.0;
    int ops = 0;
    in.p = data;
    in.n = size;
    index_table();
    memset(host.states, 0, sizeof(host.states));
    allocations_left = -1;
    instantiate(&in);
    while (in.n > 0 && ops++ < MAX_OPS) {
        const uint8_t op = u8(&in) % N_OPS;
        switch (op) {
            case OP_SETUP: {
                const double start = any_double(&in);
#if FUZZ_FMI_VERSION == 2
                check_status(fmi2SetupExperiment(host.instance, u8(&in) & 1, any_double(&in), start,
                                                 u8(&in) & 1, any_double(&in)));
#else
                check_status(fmi3EnterInitializationMode(host.instance, u8(&in) & 1, any_double(&in),
                                                         start, u8(&in) & 1, any_double(&in)));
#endif
                t = isfinite(start) ? start : 0.0;
                break;
            }
            case OP_ENTER_INIT:
#if FUZZ_FMI_VERSION == 2
                check_status(fmi2EnterInitializationMode(host.instance));
#else
                check_status(fmi3EnterInitializationMode(host.instance, fmi3False, 0.0, 0.0, fmi3False, 0.0));
#endif
                break;
            case OP_EXIT_INIT:
                check_status(FMI_(ExitInitializationMode)(host.instance));
                break;
            case OP_SET_REAL: op_set(&in, FMU_REAL); break;
            case OP_SET_INTEGER: op_set(&in, u8(&in) % 2 ? FMU_ENUMERATION : FMU_INTEGER); break;
            case OP_SET_BOOLEAN: op_set(&in, FMU_BOOLEAN); break;
            case OP_SET_STRING: op_set(&in, FMU_STRING); break;
            case OP_GET: op_get(&in); break;
            case OP_STEP: {
                const double h = any_double(&in);
                const double at = (u8(&in) & 1) ? any_double(&in) : t;
                check_status(do_step(at, h));
                if (isfinite(h) && h > 0 && h < 1.0) t = at + h;
                break;
            }
            case OP_RUN: op_run(&in, &t); break;
            case OP_GET_STATE: op_get_state(&in); break;
            case OP_SET_STATE: op_set_state(&in); break;
            case OP_FREE_STATE: op_free_state(&in); break;
            case OP_SERIALIZE: op_serialize(&in); break;
            case OP_DESERIALIZE_RAW: op_deserialize_raw(&in); break;
            case OP_RESET:
                check_status(FMI_(Reset)(host.instance));
                t = 0.0;
                break;
            case OP_TERMINATE:
                check_status(FMI_(Terminate)(host.instance));
                break;
            case OP_DEBUG_LOGGING: op_debug_logging(&in); break;
            case OP_OTHER: op_other(&in); break;
            case OP_REINSTANTIATE:
                free_instance();
                instantiate(&in);
                t = 0.0;
                break;
            case OP_FAIL_ALLOCATION: allocations_left = u8(&in) % 4; break;
        }
    }
    allocations_left = -1;
    free_instance();
    return 0;
}
