/*
 * What the plumbing (fmu.c) needs of a model (model.c). Each FMU is built from one
 * model.c, which defines ModelData in its model.h and these functions.
 */
#ifndef MTN_MODEL_API_H
#define MTN_MODEL_API_H

#include "fmu_types.h"

typedef struct ModelDataTag ModelData;

/* back to the state after instantiation (parameters are values, not model data) */
void model_reset(ModelData *model);

/* The start values of the table are already in values; nothing to do for most models. */
void model_set_defaults(FmuValues *values);

/* exitInitializationMode: validate the parameters (FMU_ERROR with the reason in message),
   build the model and write its outputs */
FmuStatus model_initialize(ModelData *model, FmuValues *values, char *message, size_t size);

/* a tunable parameter changed after initialisation: validate and apply, keep the state */
FmuStatus model_retune(ModelData *model, FmuValues *values, char *message, size_t size);

/* one communication step [t, t + h), t from the experiment's start time: read inputs,
   advance, write outputs. On FMU_DISCARD the reason is in message and the state is as
   before the call. */
FmuStatus model_do_step(ModelData *model, FmuValues *values, double t, double h,
                        char *message, size_t size);

/* A portable copy of the model state for serialised FMU states (for the controller, the
   bytes of mtn_fmu.controller.ControllerState.to_bytes()). Returns the size needed;
   writes only if it fits in size. */
size_t model_portable_state(const ModelData *model, unsigned char *buffer, size_t size);

/* What a serialised FMU state keeps of the model besides its portable state, as bits
   (the controller: 1 when it diverged and refuses to step). */
unsigned model_state_flags(const ModelData *model);

/* Deserialisation: load a portable state (and its flags) into a model that
   model_initialize has just built from the state's parameter values. Every byte is
   checked first (sizes, structure, counters, flags, finiteness where the model needs
   it): FMU_ERROR with the reason in message if it is not a state this model can have
   written, and then the model is not to be used. */
FmuStatus model_load_state(ModelData *model, const unsigned char *bytes, size_t count,
                           unsigned flags, char *message, size_t size);

#endif
