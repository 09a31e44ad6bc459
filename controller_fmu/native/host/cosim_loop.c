/*
 * cosim_loop: the communication loop of mtn_fmu.cosim.cosimulate in C, a shared library
 * loaded with ctypes (mtn_fmu/native_loop.py). Python loads and instantiates the two FMUs
 * with FMPy (logging, parameters, initialisation, errors and results stay there) and hands
 * this library the FMI entry points of the two instances (FMI 2.0 or 3.0 each) and
 * preallocated arrays; mtn_loop_run steps the points [first, last) in Gauss-Seidel order,
 * exactly as the Python loop of cosim.py does (same calls, same arguments, same order, the
 * same arithmetic on the fed-back values), so both give the same numbers bit for bit:
 *
 *   point k:  plant get (the row k of plant_rows)
 *             fed = plant_rows[max(k - delay, 0)][feed] (+ noise[k]) (quantised)
 *             controller set (fed..., references[k]); controller doStep(times[k], h)
 *             controller get (the row k of ctrl_rows)
 *             k < steps: plant set (drive_scale * ctrl_rows[k][drive]); plant doStep
 *
 * Built by controller_fmu.native.toolchain.compile_loop_library with the flags of the native
 * FMUs (-std=c99 -pedantic -O2 -ffp-contract=off ...), against FMPy's FMI headers.
 */
#include <math.h>
#include <stddef.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#if defined(_WIN32)
#define MTN_LOOP_EXPORT __declspec(dllexport)
#else
#define MTN_LOOP_EXPORT __attribute__((visibility("default")))
#endif

/* Any function (cast to its FMI type where it is called). */
typedef void (*mtn_function)(void);

/* One FMU instance: its FMI version and the three functions of the loop. */
typedef struct {
    int fmi_version;       /* 2 or 3 */
    void *instance;        /* fmi2Component or fmi3Instance */
    mtn_function get_real; /* fmi2GetReal or fmi3GetFloat64 */
    mtn_function set_real; /* fmi2SetReal or fmi3SetFloat64 */
    mtn_function do_step;  /* fmi2DoStep or fmi3DoStep */
} mtn_loop_fmu;

/* The loop: its arrays are owned by Python (NumPy and ctypes), rows are C-contiguous. */
typedef struct {
    mtn_loop_fmu controller;
    mtn_loop_fmu plant;
    size_t steps;              /* the points are 0 .. steps */
    double step_size;          /* h */
    const double *times;       /* steps + 1: t_0 + k h */
    const double *references;  /* steps + 1: y_ref(t_k) */
    const unsigned int *plant_out_vr; /* plant outputs read at every point */
    size_t plant_out_n;
    double *plant_rows;        /* (steps + 1) x plant_out_n */
    const unsigned int *ctrl_in_vr; /* fed-back inputs, then the reference input */
    size_t ctrl_in_n;
    double *ctrl_in;           /* ctrl_in_n: the values set into the controller */
    const unsigned int *ctrl_out_vr;
    size_t ctrl_out_n;
    double *ctrl_rows;         /* (steps + 1) x ctrl_out_n */
    const unsigned int *plant_in_vr;
    size_t plant_in_n;
    double *plant_in;          /* plant_in_n: the values set into the plant */
    const size_t *feed;        /* ctrl_in_n - 1 columns of plant_rows */
    const size_t *drive;       /* plant_in_n columns of ctrl_rows */
    double drive_scale;
    long direct;               /* >= 0: the plant reads its one input at this column of
                                  ctrl_rows (one drive, scale 1); -1: through plant_in */
    int measured;              /* 0: the fed-back values as they are (no noise, delay or
                                  quantisation); 1: the sensor below */
    const double *noise;       /* NULL or steps + 1, added to every fed-back value */
    size_t delay;              /* points */
    double quantization;       /* 0: none */
} mtn_loop;

/* Why mtn_loop_run stopped before `last`. */
typedef struct {
    size_t point;  /* the point k */
    int call;      /* MTN_CALL_*: which call */
    int status;    /* the FMI status it returned */
    double value;  /* MTN_STOP_QUANTIZE: the value that cannot be rounded */
} mtn_loop_stop;

enum { MTN_DONE = 0, MTN_STOP_STATUS = 1, MTN_STOP_TERMINATE = 2, MTN_STOP_QUANTIZE = 3 };

enum {
    MTN_CALL_PLANT_GET = 0,
    MTN_CALL_CONTROLLER_SET = 1,
    MTN_CALL_CONTROLLER_STEP = 2,
    MTN_CALL_CONTROLLER_GET = 3,
    MTN_CALL_PLANT_SET = 4,
    MTN_CALL_PLANT_STEP = 5
};

static int get_real(const mtn_loop_fmu *f, const unsigned int *vr, size_t n, double *values) {
    if (f->fmi_version == 2) {
        fmi2GetRealTYPE *fn = (fmi2GetRealTYPE *)f->get_real;
        return (int)fn((fmi2Component)f->instance, vr, n, values);
    } else {
        fmi3GetFloat64TYPE *fn = (fmi3GetFloat64TYPE *)f->get_real;
        return (int)fn((fmi3Instance)f->instance, vr, n, values, n);
    }
}

static int set_real(const mtn_loop_fmu *f, const unsigned int *vr, size_t n,
                    const double *values) {
    if (f->fmi_version == 2) {
        fmi2SetRealTYPE *fn = (fmi2SetRealTYPE *)f->set_real;
        return (int)fn((fmi2Component)f->instance, vr, n, values);
    } else {
        fmi3SetFloat64TYPE *fn = (fmi3SetFloat64TYPE *)f->set_real;
        return (int)fn((fmi3Instance)f->instance, vr, n, values, n);
    }
}

/* doStep; *terminate: an FMI 3.0 FMU asked to end the simulation. */
static int do_step(const mtn_loop_fmu *f, double t, double h, int *terminate) {
    if (f->fmi_version == 2) {
        fmi2DoStepTYPE *fn = (fmi2DoStepTYPE *)f->do_step;
        return (int)fn((fmi2Component)f->instance, t, h, fmi2True);
    } else {
        fmi3DoStepTYPE *fn = (fmi3DoStepTYPE *)f->do_step;
        fmi3Boolean event = fmi3False, stop = fmi3False, early = fmi3False;
        fmi3Float64 reached = t;
        int status = (int)fn((fmi3Instance)f->instance, t, h, fmi3True, &event, &stop, &early,
                             &reached);
        *terminate = stop ? 1 : 0;
        return status;
    }
}

static int stopped(mtn_loop_stop *stop, size_t k, int call, int status, int why) {
    stop->point = k;
    stop->call = call;
    stop->status = status;
    return why;
}

/*
 * Steps the points first .. last - 1 (last <= steps + 1). Returns MTN_DONE, or why it
 * stopped at stop->point: a status worse than warning (MTN_STOP_STATUS), an FMI 3.0 doStep
 * that asked to terminate (MTN_STOP_TERMINATE), a fed-back value that cannot be quantised
 * (non-finite, MTN_STOP_QUANTIZE: Python raises what Python's round raises).
 */
MTN_LOOP_EXPORT int mtn_loop_run(const mtn_loop *loop, size_t first, size_t last,
                                 mtn_loop_stop *stop) {
    const mtn_loop_fmu *c = &loop->controller, *p = &loop->plant;
    const size_t n_fed = loop->ctrl_in_n - 1;
    size_t k, j;
    for (k = first; k < last; k++) {
        const double t = loop->times[k];
        double *p_row = loop->plant_rows + k * loop->plant_out_n;
        double *c_row = loop->ctrl_rows + k * loop->ctrl_out_n;
        int status, terminate = 0;
        status = get_real(p, loop->plant_out_vr, loop->plant_out_n, p_row);
        if (status > 1) return stopped(stop, k, MTN_CALL_PLANT_GET, status, MTN_STOP_STATUS);
        if (loop->measured) {
            const double *row = loop->plant_rows +
                                (k > loop->delay ? k - loop->delay : 0) * loop->plant_out_n;
            for (j = 0; j < n_fed; j++) {
                double v = row[loop->feed[j]];
                if (loop->noise != NULL) v = v + loop->noise[k];
                if (loop->quantization != 0.0) {
                    double q;
                    if (!isfinite(v / loop->quantization)) {
                        stop->value = v / loop->quantization;
                        return stopped(stop, k, MTN_CALL_CONTROLLER_SET, 0, MTN_STOP_QUANTIZE);
                    }
                    /* Python's round: to nearest, ties to even, an integer (so no -0) */
                    q = nearbyint(v / loop->quantization);
                    if (q == 0.0) q = 0.0;
                    v = loop->quantization * q;
                }
                loop->ctrl_in[j] = v;
            }
        } else {
            for (j = 0; j < n_fed; j++) loop->ctrl_in[j] = p_row[j];
        }
        loop->ctrl_in[n_fed] = loop->references[k];
        status = set_real(c, loop->ctrl_in_vr, loop->ctrl_in_n, loop->ctrl_in);
        if (status > 1)
            return stopped(stop, k, MTN_CALL_CONTROLLER_SET, status, MTN_STOP_STATUS);
        status = do_step(c, t, loop->step_size, &terminate);
        if (status > 1)
            return stopped(stop, k, MTN_CALL_CONTROLLER_STEP, status, MTN_STOP_STATUS);
        if (terminate)
            return stopped(stop, k, MTN_CALL_CONTROLLER_STEP, status, MTN_STOP_TERMINATE);
        status = get_real(c, loop->ctrl_out_vr, loop->ctrl_out_n, c_row);
        if (status > 1)
            return stopped(stop, k, MTN_CALL_CONTROLLER_GET, status, MTN_STOP_STATUS);
        if (k < loop->steps) {
            if (loop->direct >= 0) {
                status = set_real(p, loop->plant_in_vr, 1, c_row + loop->direct);
            } else {
                for (j = 0; j < loop->plant_in_n; j++)
                    loop->plant_in[j] = loop->drive_scale * c_row[loop->drive[j]];
                status = set_real(p, loop->plant_in_vr, loop->plant_in_n, loop->plant_in);
            }
            if (status > 1)
                return stopped(stop, k, MTN_CALL_PLANT_SET, status, MTN_STOP_STATUS);
            status = do_step(p, t, loop->step_size, &terminate);
            if (status > 1)
                return stopped(stop, k, MTN_CALL_PLANT_STEP, status, MTN_STOP_STATUS);
            if (terminate)
                return stopped(stop, k, MTN_CALL_PLANT_STEP, status, MTN_STOP_TERMINATE);
        }
    }
    return MTN_DONE;
}
