/*
 * Types shared by the plumbing (fmu.c), the FMI interfaces (fmi2.c, fmi3.c) and a model
 * (model.c): the variable table, the values of one instance, statuses and messages.
 *
 * The variable table and the value references come from the generated header
 * "variables.h", written by controller_fmu/native/generate.py from the same Python table
 * that describes the Python FMU (controller_fmu.variables.controller_spec or
 * plant_models.hydraulic_fmu.plant_spec): names, types and value references are never
 * typed twice.
 */
#ifndef MTN_FMU_TYPES_H
#define MTN_FMU_TYPES_H

#include <stddef.h>

typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 } FmuStatus;

/* An Enumeration is held as an Integer (its item's value, 1 .. item_count); FMI 2.0 gets
   and sets it with fmi2GetInteger/fmi2SetInteger, FMI 3.0 with fmi3GetInt64/fmi3SetInt64. */
typedef enum { FMU_REAL, FMU_INTEGER, FMU_BOOLEAN, FMU_STRING, FMU_ENUMERATION } FmuType;

typedef enum { FMU_INPUT, FMU_OUTPUT, FMU_PARAMETER, FMU_LOCAL, FMU_INDEPENDENT } FmuCausality;

typedef enum { FMU_CONSTANT, FMU_FIXED, FMU_TUNABLE, FMU_DISCRETE, FMU_CONTINUOUS } FmuVariability;

/* one row of the variable table; the value reference is the row number (the last row is
   the independent variable time, which only the FMI 3.0 model description lists) */
typedef struct {
    const char *name;
    FmuType type;
    FmuCausality causality;
    FmuVariability variability;
    double start_real;        /* Real start (0 for outputs) */
    int start_integer;        /* Integer and Boolean start */
    const char *start_string; /* String start, else NULL */
    int item_count;           /* Enumeration: its items are 1 .. item_count */
    const char *const *items; /* Enumeration: the items' names (items[k - 1] of value k) */
} FmuVariable;

/* longest String value kept (the longer part of a value is cut off and flagged) */
#define FMU_STRING_SIZE 64

#include "variables.h"

/* The values of every variable, indexed by value reference (as the Python slave's list).
   Plain data: copied whole for the FMU state. */
typedef struct {
    double real[N_VARIABLES];
    int integer[N_VARIABLES]; /* Integer, Enumeration and Boolean */
    char string[N_VARIABLES][FMU_STRING_SIZE];
    unsigned char truncated[N_VARIABLES]; /* a String value did not fit */
} FmuValues;

/* Size of the message buffers the model writes into. */
#define FMU_MESSAGE_SIZE 1024

/* Python's repr() of a float ('0.005', '1e-05', 'inf', 'nan'), for messages that read
   exactly as the Python core's. */
void fmu_repr(double x, char *out, size_t size);

/* printf-like append to a message buffer (truncates safely) */
void fmu_append(char *buffer, size_t size, const char *format, ...);

#endif
