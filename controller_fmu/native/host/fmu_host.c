/*
 * fmu_host: a small co-simulation master in C99 that runs the native controller FMU with
 * the native plant FMU, with no Python in the process. It loads the two FMU binaries
 * (dlopen on POSIX, LoadLibrary on Windows; FMI 2.0 or FMI 3.0 Co-Simulation),
 * instantiates them, steps the loop in Gauss-Seidel order (plant output -> controller ->
 * plant) with y_ref = 1 (the paper's unit step), prints the tracking metrics, and frees
 * everything. Along the way it checks what the FMU contract promises:
 *
 *   - a non-finite y makes the controller's doStep return discard, the host goes on;
 *   - an FMU state saved half way, restored after the end and stepped again reproduces
 *     the second half bit for bit (also through serialise / deserialise);
 *   - no Python library is mapped into the process.
 *
 * Usage (one LOOP, or several, run one after the other in this process):
 *   fmu_host LOOP [LOOP ...]
 *   LOOP = VERSION STEPS H CTRL_LIB CTRL_TOKEN PLANT_LIB PLANT_TOKEN
 *          CTRL_VR_Y CTRL_VR_YREF CTRL_VR_U PLANT_VR_U PLANT_VR_Y
 *
 * Prints, per loop, "loop <i>: FMI <version>, <steps> steps", one line per check,
 * "final y=<%.17g> u=<%.17g>" and "metrics rmse=<%.17g> mae=<%.17g> mape=<%.17g>" (over
 * the STEPS + 1 communication points of [0, STEPS H] against y_ref = 1, MAPE in percent);
 * then "PASSED" and exit code 0 when every check of every loop passed ("FAILED", 1
 * otherwise; 2 for unusable arguments or binaries).
 * Build: controller_fmu.native.toolchain.compile_host, i.e. cc -std=c99 -pedantic -Wall
 * -Wextra -Werror -I<fmi headers> fmu_host.c -ldl -lm, or x86_64-w64-mingw32-gcc ... -lm.
 */
#ifdef _WIN32
#include <windows.h>
#include <tlhelp32.h>
#else
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#endif

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

#define ARGS_PER_LOOP 12
#define REFERENCE 1.0 /* y_ref: the unit step at t = 0 */

static int failures = 0;

static void check(int ok, const char *what) {
    printf("%s: %s\n", ok ? "ok" : "FAILED", what);
    if (!ok) failures++;
}

/* -- what differs between POSIX and Windows: loading, the clock, the mapped modules ------ */

#ifdef _WIN32
typedef HMODULE Library;

static Library library_open(const char *path) { return LoadLibraryA(path); }

static void *library_symbol(Library library, const char *name) {
    FARPROC fn = GetProcAddress(library, name);
    void *address = NULL;
    memcpy(&address, &fn, sizeof(address)); /* the function's address, bit for bit */
    return address;
}

static void library_close(Library library) { FreeLibrary(library); }

static const char *library_error(void) {
    static char text[64];
    snprintf(text, sizeof(text), "Windows error %lu", (unsigned long)GetLastError());
    return text;
}

static double clock_seconds(void) {
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
}

static int python_mapped(void) {
    MODULEENTRY32 module;
    int found = 0;
    HANDLE snapshot = CreateToolhelp32Snapshot(TH32CS_SNAPMODULE, 0);
    if (snapshot == INVALID_HANDLE_VALUE) return 0;
    module.dwSize = sizeof(module);
    if (Module32First(snapshot, &module)) {
        do {
            if (strstr(module.szModule, "python") != NULL) found = 1;
        } while (Module32Next(snapshot, &module));
    }
    CloseHandle(snapshot);
    return found;
}
#else
typedef void *Library;

static Library library_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }

static void *library_symbol(Library library, const char *name) { return dlsym(library, name); }

static void library_close(Library library) { dlclose(library); }

static const char *library_error(void) { return dlerror(); }

static double clock_seconds(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

static int python_mapped(void) {
    char line[4096];
    int found = 0;
    FILE *maps = fopen("/proc/self/maps", "r");
    if (maps == NULL) return 0;
    while (fgets(line, sizeof(line), maps) != NULL)
        if (strstr(line, "libpython") != NULL) found = 1;
    fclose(maps);
    return found;
}
#endif

/* -- loading ------------------------------------------------------------------------------ */

static void *symbol(Library library, const char *name) {
    void *fn = library_symbol(library, name);
    if (fn == NULL) {
        fprintf(stderr, "missing symbol %s: %s\n", name, library_error());
        exit(2);
    }
    return fn;
}

/* dlsym / GetProcAddress give a function's address as void *; copy the bits into the
   typed pointer (ISO C has no conversion between object and function pointers) */
#define LOAD(lib, api, name) *(void **)(&(api)->name) = symbol((lib), #name)

/* the FMI 2.0 functions the host calls */
typedef struct {
    Library library;
    fmi2InstantiateTYPE *fmi2Instantiate;
    fmi2FreeInstanceTYPE *fmi2FreeInstance;
    fmi2SetupExperimentTYPE *fmi2SetupExperiment;
    fmi2EnterInitializationModeTYPE *fmi2EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *fmi2ExitInitializationMode;
    fmi2TerminateTYPE *fmi2Terminate;
    fmi2GetRealTYPE *fmi2GetReal;
    fmi2SetRealTYPE *fmi2SetReal;
    fmi2DoStepTYPE *fmi2DoStep;
    fmi2GetFMUstateTYPE *fmi2GetFMUstate;
    fmi2SetFMUstateTYPE *fmi2SetFMUstate;
    fmi2FreeFMUstateTYPE *fmi2FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *fmi2SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *fmi2SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *fmi2DeSerializeFMUstate;
} Api2;

typedef struct {
    Library library;
    fmi3InstantiateCoSimulationTYPE *fmi3InstantiateCoSimulation;
    fmi3FreeInstanceTYPE *fmi3FreeInstance;
    fmi3EnterInitializationModeTYPE *fmi3EnterInitializationMode;
    fmi3ExitInitializationModeTYPE *fmi3ExitInitializationMode;
    fmi3TerminateTYPE *fmi3Terminate;
    fmi3GetFloat64TYPE *fmi3GetFloat64;
    fmi3SetFloat64TYPE *fmi3SetFloat64;
    fmi3DoStepTYPE *fmi3DoStep;
    fmi3GetFMUStateTYPE *fmi3GetFMUState;
    fmi3SetFMUStateTYPE *fmi3SetFMUState;
    fmi3FreeFMUStateTYPE *fmi3FreeFMUState;
    fmi3SerializedFMUStateSizeTYPE *fmi3SerializedFMUStateSize;
    fmi3SerializeFMUStateTYPE *fmi3SerializeFMUState;
    fmi3DeserializeFMUStateTYPE *fmi3DeserializeFMUState;
} Api3;

static Library open_library(const char *path) {
    Library library = library_open(path);
    if (library == NULL) {
        fprintf(stderr, "cannot load %s: %s\n", path, library_error());
        exit(2);
    }
    return library;
}

static void load2(Api2 *api, const char *path) {
    Library lib = api->library = open_library(path);
    LOAD(lib, api, fmi2Instantiate);
    LOAD(lib, api, fmi2FreeInstance);
    LOAD(lib, api, fmi2SetupExperiment);
    LOAD(lib, api, fmi2EnterInitializationMode);
    LOAD(lib, api, fmi2ExitInitializationMode);
    LOAD(lib, api, fmi2Terminate);
    LOAD(lib, api, fmi2GetReal);
    LOAD(lib, api, fmi2SetReal);
    LOAD(lib, api, fmi2DoStep);
    LOAD(lib, api, fmi2GetFMUstate);
    LOAD(lib, api, fmi2SetFMUstate);
    LOAD(lib, api, fmi2FreeFMUstate);
    LOAD(lib, api, fmi2SerializedFMUstateSize);
    LOAD(lib, api, fmi2SerializeFMUstate);
    LOAD(lib, api, fmi2DeSerializeFMUstate);
}

static void load3(Api3 *api, const char *path) {
    Library lib = api->library = open_library(path);
    LOAD(lib, api, fmi3InstantiateCoSimulation);
    LOAD(lib, api, fmi3FreeInstance);
    LOAD(lib, api, fmi3EnterInitializationMode);
    LOAD(lib, api, fmi3ExitInitializationMode);
    LOAD(lib, api, fmi3Terminate);
    LOAD(lib, api, fmi3GetFloat64);
    LOAD(lib, api, fmi3SetFloat64);
    LOAD(lib, api, fmi3DoStep);
    LOAD(lib, api, fmi3GetFMUState);
    LOAD(lib, api, fmi3SetFMUState);
    LOAD(lib, api, fmi3FreeFMUState);
    LOAD(lib, api, fmi3SerializedFMUStateSize);
    LOAD(lib, api, fmi3SerializeFMUState);
    LOAD(lib, api, fmi3DeserializeFMUState);
}

/* -- callbacks ------------------------------------------------------------------------------ */

static int discards_logged = 0;

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...) {
    (void)env;
    if (status == fmi2Discard) discards_logged++;
    fprintf(stderr, "[%d] %s %s: %s\n", (int)status, name, category, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    if (status == fmi3Discard) discards_logged++;
    fprintf(stderr, "[%d] %s %s: %s\n", (int)status, (const char *)env, category, message);
}

/* -- one loop, either FMI version ------------------------------------------------------------ */

typedef struct {
    int version;
    Api2 a2[2];
    Api3 a3[2];
    void *instance[2]; /* 0: controller, 1: plant */
    unsigned vr_y, vr_yref, vr_u, plant_vr_u, plant_vr_y;
    double h;
} Loop;

static int do_step(Loop *loop, int which, double t) {
    if (loop->version == 2)
        return (int)loop->a2[which].fmi2DoStep(loop->instance[which], t, loop->h, fmi2True);
    {
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        return (int)loop->a3[which].fmi3DoStep(loop->instance[which], t, loop->h, fmi3True, &event,
                                               &terminate, &early, &last);
    }
}

static void set_real(Loop *loop, int which, unsigned vr, double value) {
    if (loop->version == 2)
        loop->a2[which].fmi2SetReal(loop->instance[which], &vr, 1, &value);
    else
        loop->a3[which].fmi3SetFloat64(loop->instance[which], &vr, 1, &value, 1);
}

static double get_real(Loop *loop, int which, unsigned vr) {
    double value = NAN;
    if (loop->version == 2)
        loop->a2[which].fmi2GetReal(loop->instance[which], &vr, 1, &value);
    else
        loop->a3[which].fmi3GetFloat64(loop->instance[which], &vr, 1, &value, 1);
    return value;
}

static void *get_state(Loop *loop, int which) {
    void *state = NULL;
    if (loop->version == 2)
        loop->a2[which].fmi2GetFMUstate(loop->instance[which], &state);
    else
        loop->a3[which].fmi3GetFMUState(loop->instance[which], &state);
    return state;
}

static void set_state(Loop *loop, int which, void *state) {
    if (loop->version == 2)
        loop->a2[which].fmi2SetFMUstate(loop->instance[which], state);
    else
        loop->a3[which].fmi3SetFMUState(loop->instance[which], state);
}

static void free_state(Loop *loop, int which, void **state) {
    if (loop->version == 2)
        loop->a2[which].fmi2FreeFMUstate(loop->instance[which], state);
    else
        loop->a3[which].fmi3FreeFMUState(loop->instance[which], state);
}

/* serialise and deserialise a state: returns a new state */
static void *round_trip(Loop *loop, int which, void *state) {
    size_t size = 0;
    unsigned char *bytes;
    void *copy = NULL;
    if (loop->version == 2)
        loop->a2[which].fmi2SerializedFMUstateSize(loop->instance[which], state, &size);
    else
        loop->a3[which].fmi3SerializedFMUStateSize(loop->instance[which], state, &size);
    bytes = (unsigned char *)malloc(size);
    if (bytes == NULL) return NULL;
    if (loop->version == 2) {
        loop->a2[which].fmi2SerializeFMUstate(loop->instance[which], state, (fmi2Byte *)bytes, size);
        loop->a2[which].fmi2DeSerializeFMUstate(loop->instance[which], (fmi2Byte *)bytes, size,
                                                &copy);
    } else {
        loop->a3[which].fmi3SerializeFMUState(loop->instance[which], state, bytes, size);
        loop->a3[which].fmi3DeserializeFMUState(loop->instance[which], bytes, size, &copy);
    }
    free(bytes);
    return copy;
}

/* steps k0 .. k1-1 of the loop with y_ref = 1; the y read and the u set at step k into
   y[k] and u[k] */
static int run(Loop *loop, long k0, long k1, double *y, double *u) {
    long k;
    for (k = k0; k < k1; k++) {
        const double t = (double)k * loop->h; /* from the step counter, never accumulated */
        y[k] = get_real(loop, 1, loop->plant_vr_y);
        set_real(loop, 0, loop->vr_y, y[k]);
        set_real(loop, 0, loop->vr_yref, REFERENCE);
        if (do_step(loop, 0, t) != 0) return 0;
        u[k] = get_real(loop, 0, loop->vr_u);
        set_real(loop, 1, loop->plant_vr_u, u[k]);
        if (do_step(loop, 1, t) != 0) return 0;
    }
    return 1;
}

/* RMSE, MAE and MAPE (%) of y[0 .. count-1] against y_ref = 1, as mtn_fmu.metrics */
static void print_metrics(const double *y, long count) {
    double squares = 0.0, absolute = 0.0;
    long k;
    for (k = 0; k < count; k++) {
        const double e = y[k] - REFERENCE;
        squares += e * e;
        absolute += fabs(e);
    }
    printf("metrics rmse=%.17g mae=%.17g mape=%.17g\n", sqrt(squares / (double)count),
           absolute / (double)count, 100.0 * absolute / (double)count / fabs(REFERENCE));
}

/* one loop, from its ARGS_PER_LOOP arguments; 2 if they or the binaries are unusable */
static int run_loop(char **argv) {
    static fmi2CallbackFunctions callbacks = {logger2, calloc, free, NULL, NULL};
    static char names[2][16] = {"controller", "plant"};
    Loop loop;
    long steps, half;
    double *y, *y_again, *u, *again, *from_bytes;
    void *saved[2], *restored[2];
    int which, status, same, same_bytes;
    double t0;

    memset(&loop, 0, sizeof(loop));
    loop.version = atoi(argv[0]);
    steps = atol(argv[1]);
    loop.h = atof(argv[2]);
    loop.vr_y = (unsigned)atol(argv[7]);
    loop.vr_yref = (unsigned)atol(argv[8]);
    loop.vr_u = (unsigned)atol(argv[9]);
    loop.plant_vr_u = (unsigned)atol(argv[10]);
    loop.plant_vr_y = (unsigned)atol(argv[11]);
    if ((loop.version != 2 && loop.version != 3) || steps < 2 || !(loop.h > 0.0)) {
        fprintf(stderr, "need VERSION 2 or 3, STEPS >= 2 and H > 0, got %s %s %s\n", argv[0],
                argv[1], argv[2]);
        return 2;
    }
    half = steps / 2;
    discards_logged = 0;

    for (which = 0; which < 2; which++) {
        const char *lib = argv[3 + 2 * which], *token = argv[4 + 2 * which];
        if (loop.version == 2) {
            load2(&loop.a2[which], lib);
            loop.instance[which] = loop.a2[which].fmi2Instantiate(
                names[which], fmi2CoSimulation, token, NULL, &callbacks, fmi2False, fmi2False);
        } else {
            load3(&loop.a3[which], lib);
            loop.instance[which] = loop.a3[which].fmi3InstantiateCoSimulation(
                names[which], token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                names[which], logger3, NULL);
        }
        if (loop.instance[which] == NULL) {
            fprintf(stderr, "cannot instantiate %s\n", names[which]);
            return 2;
        }
        if (loop.version == 2) {
            loop.a2[which].fmi2SetupExperiment(loop.instance[which], fmi2False, 0.0, 0.0, fmi2False,
                                               0.0);
            loop.a2[which].fmi2EnterInitializationMode(loop.instance[which]);
            status = (int)loop.a2[which].fmi2ExitInitializationMode(loop.instance[which]);
        } else {
            loop.a3[which].fmi3EnterInitializationMode(loop.instance[which], fmi3False, 0.0, 0.0,
                                                       fmi3False, 0.0);
            status = (int)loop.a3[which].fmi3ExitInitializationMode(loop.instance[which]);
        }
        check(status == 0, names[which]);
    }
    check(!python_mapped(), "no Python library in the process");

    y = (double *)calloc((size_t)steps + 1, sizeof(double));
    u = (double *)calloc((size_t)steps, sizeof(double));
    y_again = (double *)calloc((size_t)steps + 1, sizeof(double));
    again = (double *)calloc((size_t)steps, sizeof(double));
    from_bytes = (double *)calloc((size_t)steps, sizeof(double));
    if (y == NULL || y_again == NULL || u == NULL || again == NULL || from_bytes == NULL) return 2;

    t0 = clock_seconds();
    check(run(&loop, 0, half, y, u), "first half of the loop");
    printf("loop: %.3f us per step (controller and plant)\n",
           (clock_seconds() - t0) * 1e6 / (double)half);
    for (which = 0; which < 2; which++) {
        saved[which] = get_state(&loop, which);
        restored[which] = round_trip(&loop, which, saved[which]);
    }
    check(run(&loop, half, steps, y, u), "second half of the loop");
    y[steps] = get_real(&loop, 1, loop.plant_vr_y);
    printf("final y=%.17g u=%.17g\n", y[steps], u[steps - 1]);
    print_metrics(y, steps + 1);

    /* back to the middle: the second half again, bit for bit */
    for (which = 0; which < 2; which++) set_state(&loop, which, saved[which]);
    check(run(&loop, half, steps, y_again, again), "second half again");
    for (which = 0; which < 2; which++) set_state(&loop, which, restored[which]);
    check(run(&loop, half, steps, y_again, from_bytes), "second half from the deserialised state");
    same = memcmp(u + half, again + half, sizeof(double) * (size_t)(steps - half)) == 0;
    same_bytes = memcmp(u + half, from_bytes + half, sizeof(double) * (size_t)(steps - half)) == 0;
    check(same, "restored state continues bit for bit");
    check(same_bytes, "deserialised state continues bit for bit");

    /* a non-finite measurement: discard, logged, and the loop goes on */
    set_real(&loop, 0, loop.vr_y, NAN);
    status = do_step(&loop, 0, (double)steps * loop.h);
    check(status == 2 && discards_logged > 0, "non-finite y gives discard");
    set_real(&loop, 0, loop.vr_y, get_real(&loop, 1, loop.plant_vr_y));
    status = do_step(&loop, 0, (double)steps * loop.h);
    check(status == 0 && isfinite(get_real(&loop, 0, loop.vr_u)), "the next step is fine");

    for (which = 0; which < 2; which++) {
        free_state(&loop, which, &saved[which]);
        free_state(&loop, which, &restored[which]);
        if (loop.version == 2) {
            loop.a2[which].fmi2Terminate(loop.instance[which]);
            loop.a2[which].fmi2FreeInstance(loop.instance[which]);
            library_close(loop.a2[which].library);
        } else {
            loop.a3[which].fmi3Terminate(loop.instance[which]);
            loop.a3[which].fmi3FreeInstance(loop.instance[which]);
            library_close(loop.a3[which].library);
        }
    }
    free(y);
    free(y_again);
    free(u);
    free(again);
    free(from_bytes);
    return 0;
}

int main(int argc, char **argv) {
    int i, loops = (argc - 1) / ARGS_PER_LOOP;
    if (argc < 1 + ARGS_PER_LOOP || (argc - 1) % ARGS_PER_LOOP != 0) {
        fprintf(stderr,
                "usage: %s LOOP [LOOP ...], LOOP = VERSION STEPS H CTRL_LIB CTRL_TOKEN "
                "PLANT_LIB PLANT_TOKEN CTRL_VR_Y CTRL_VR_YREF CTRL_VR_U PLANT_VR_U PLANT_VR_Y\n",
                argv[0]);
        return 2;
    }
    for (i = 0; i < loops; i++) {
        char **args = argv + 1 + i * ARGS_PER_LOOP;
        printf("loop %d: FMI %s, %s steps\n", i + 1, args[0], args[1]);
        fflush(stdout);
        if (run_loop(args) != 0) return 2;
    }
    printf("%s\n", failures ? "FAILED" : "PASSED");
    return failures ? 1 : 0;
}
