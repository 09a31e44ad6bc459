/*
 * me_plant: a Model Exchange FMU (FMI 2.0 or 3.0) stepped like a co-simulation slave, in C,
 * with SUNDIALS' CVODE, for the native loop (cosim_loop.c, mtn_fmu/cosim/native_me.py). The
 * same semantics as mtn_fmu.cosim.model_exchange.ModelExchangeStepper: BDF with a dense
 * linear solver, the input held over each communication step, the solver re-initialised at
 * every communication point, an input change that flips an event indicator an external
 * event, state events (CVodeRootInit) and time events stopping the integration for the
 * event iteration, completedIntegratorStep after every solver step where the FMU needs it.
 *
 * mtn_me_get_real, mtn_me_set_real and mtn_me_do_step have the types of fmi2GetReal,
 * fmi2SetReal and fmi2DoStep, with the mtn_me_plant as the component, so the loop steps an
 * ME plant (of either FMI version) as an FMI 2.0 co-simulation FMU.
 */
#ifndef MTN_ME_PLANT_H
#define MTN_ME_PLANT_H

#include <stddef.h>

#include "fmi2FunctionTypes.h"

/* Any function (cast to its FMI type where it is called). */
typedef void (*mtn_me_function)(void);

/* The FMU instance (FMPy instantiated and initialised it) and how to integrate it. */
typedef struct {
    int fmi_version;  /* 2 or 3 */
    void *instance;   /* fmi2Component or fmi3Instance, in continuous-time mode */
    mtn_me_function get_real;        /* fmi2GetReal / fmi3GetFloat64 */
    mtn_me_function set_real;        /* fmi2SetReal / fmi3SetFloat64 */
    mtn_me_function get_states;      /* fmi2GetContinuousStates / fmi3GetContinuousStates */
    mtn_me_function set_states;      /* fmi2SetContinuousStates / fmi3SetContinuousStates */
    mtn_me_function get_derivatives; /* fmi2GetDerivatives / fmi3GetContinuousStateDerivatives */
    mtn_me_function get_indicators;  /* fmi2GetEventIndicators / fmi3GetEventIndicators */
    mtn_me_function get_nominals;    /* fmi2GetNominalsOfContinuousStates / fmi3... */
    mtn_me_function set_time;        /* fmi2SetTime / fmi3SetTime */
    mtn_me_function enter_event_mode;
    mtn_me_function update_discrete_states; /* fmi2NewDiscreteStates / fmi3UpdateDiscreteStates */
    mtn_me_function enter_continuous_time_mode;
    mtn_me_function completed_integrator_step;
    size_t nx;                /* continuous states */
    size_t nz;                /* event indicators */
    int needs_completed;      /* call completedIntegratorStep after each solver step */
    double time;              /* the FMU's time now */
    int has_next_event;       /* a time event is pending at next_event */
    double next_event;
    const double *z_before;   /* nz: the indicators after the last event iteration */
    double relative_tolerance; /* the absolute one: it times each state's nominal */
    double max_step;          /* inf: CVODE's choice */
    long max_steps;           /* CVODE's maxNumSteps per communication interval */
} mtn_me_spec;

typedef struct mtn_me_plant mtn_me_plant;

#if defined(_WIN32)
#define MTN_ME_EXPORT __declspec(dllexport)
#else
#define MTN_ME_EXPORT __attribute__((visibility("default")))
#endif

/* A new plant (the spec is copied); NULL with the reason in message when it fails. */
MTN_ME_EXPORT mtn_me_plant *mtn_me_create(const mtn_me_spec *spec, char *message, size_t size);
MTN_ME_EXPORT fmi2Status mtn_me_get_real(fmi2Component plant, const fmi2ValueReference vr[], size_t n,
                           fmi2Real values[]);
MTN_ME_EXPORT fmi2Status mtn_me_set_real(fmi2Component plant, const fmi2ValueReference vr[], size_t n,
                           const fmi2Real values[]);
/* Integrates from t (the plant's time) to t + h; fmi2Error with mtn_me_message on failure. */
MTN_ME_EXPORT fmi2Status mtn_me_do_step(fmi2Component plant, fmi2Real t, fmi2Real h, fmi2Boolean no_set);
MTN_ME_EXPORT const char *mtn_me_message(const mtn_me_plant *plant);
MTN_ME_EXPORT double mtn_me_time(const mtn_me_plant *plant);
/* The number of event iterations since creation; their times into times[0 .. cap). */
MTN_ME_EXPORT size_t mtn_me_events(const mtn_me_plant *plant, double *times, size_t cap);
/* CVODE's steps and right-hand-side calls since creation. */
MTN_ME_EXPORT void mtn_me_counts(const mtn_me_plant *plant, long *steps, long *rhs_calls);
/* 1 and *time when a time event is pending. */
MTN_ME_EXPORT int mtn_me_next_event(const mtn_me_plant *plant, double *time);
MTN_ME_EXPORT void mtn_me_free(mtn_me_plant *plant);

#endif
