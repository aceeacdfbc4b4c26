/*
 * The FMU instance, common to the FMI 2.0 and FMI 3.0 layers: the model, the
 * co-simulation mode, argument checks and logging. Every function checks its
 * arguments and the mode, and returns STATUS_ERROR with a logged message that
 * names the problem instead of crashing. After an error the instance accepts
 * only getters, reset, free and the restore of a formerly stored FMU state.
 *
 * Log categories: errors go to "logStatusError" (on unless the host switches
 * that category off by name), informative messages to "logEvents" (on only
 * while debug logging is on).
 */
#ifndef DUBINS_INSTANCE_H
#define DUBINS_INSTANCE_H

#include "model.h"

/* Same numbers as fmi2Status and fmi3Status. */
typedef enum {
    STATUS_OK = 0,
    STATUS_WARNING = 1,
    STATUS_DISCARD = 2,
    STATUS_ERROR = 3,
    STATUS_FATAL = 4
} Status;

typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP = 1 << 2,
    MODE_TERMINATED = 1 << 3,
    MODE_ERROR = 1 << 4
} Mode;

#define ANY_MODE                                                                                   \
    (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_TERMINATED | MODE_ERROR)

typedef struct Instance Instance;

/* Hands one message to the importer's callback (one per FMI version). */
typedef void (*Emit)(const Instance *instance, Status status, const char *category,
                     const char *message);

/* The importer's log callback, stored as a generic function pointer and cast
 * back to its FMI type by the layer's Emit. */
typedef void (*GenericCallback)(void);

struct Instance {
    DubinsModel model;
    Mode mode;
    char *name;
    int log_errors; /* category logStatusError */
    int log_events; /* category logEvents */
    Emit emit;
    void *environment;
    GenericCallback logger;
};

DUBINS_INTERNAL Instance *instance_create(const char *function, const char *name, const char *token,
                                          int logging_on, void *environment, GenericCallback logger,
                                          Emit emit);
DUBINS_INTERNAL void instance_free(Instance *instance);

/* Log an error in `function`, put the instance in the error mode, return STATUS_ERROR. */
DUBINS_INTERNAL Status instance_error(Instance *instance, const char *function,
                                      const char *message);

/* STATUS_OK if the instance exists and is in one of the modes, else an error. */
DUBINS_INTERNAL Status instance_check(Instance *instance, const char *function, unsigned modes);

/* Switch the named log categories; with n_categories = 0, the debug messages
 * (logEvents). Errors stop only when logStatusError is switched off by name. */
DUBINS_INTERNAL Status instance_set_debug_logging(Instance *instance, const char *function,
                                                  int logging_on, size_t n_categories,
                                                  const char *const categories[]);
DUBINS_INTERNAL Status instance_setup_experiment(Instance *instance, const char *function,
                                                 double start_time);
DUBINS_INTERNAL Status instance_enter_initialization(Instance *instance, const char *function);
DUBINS_INTERNAL Status instance_exit_initialization(Instance *instance, const char *function);
DUBINS_INTERNAL Status instance_terminate(Instance *instance, const char *function);
DUBINS_INTERNAL Status instance_reset(Instance *instance, const char *function);

DUBINS_INTERNAL Status instance_get_float64(Instance *instance, const char *function,
                                            const uint32_t vr[], size_t nvr, double values[]);
DUBINS_INTERNAL Status instance_set_float64(Instance *instance, const char *function,
                                            const uint32_t vr[], size_t nvr, const double values[]);
DUBINS_INTERNAL Status instance_get_int32(Instance *instance, const char *function,
                                          const uint32_t vr[], size_t nvr, int32_t values[]);
DUBINS_INTERNAL Status instance_set_int32(Instance *instance, const char *function,
                                          const uint32_t vr[], size_t nvr, const int32_t values[]);
/* For the variable types this FMU has none of: only an empty request succeeds. */
DUBINS_INTERNAL Status instance_no_variables_of_type(Instance *instance, const char *function,
                                                     const char *type, const uint32_t vr[],
                                                     size_t nvr);

DUBINS_INTERNAL Status instance_do_step(Instance *instance, const char *function,
                                        double current_time, double h);

DUBINS_INTERNAL Status instance_get_state(Instance *instance, const char *function, void **state);
DUBINS_INTERNAL Status instance_set_state(Instance *instance, const char *function,
                                          const void *state);
DUBINS_INTERNAL Status instance_free_state(Instance *instance, const char *function, void **state);
DUBINS_INTERNAL Status instance_serialized_state_size(Instance *instance, const char *function,
                                                      const void *state, size_t *size);
DUBINS_INTERNAL Status instance_serialize_state(Instance *instance, const char *function,
                                                const void *state, uint8_t buffer[], size_t size);
DUBINS_INTERNAL Status instance_deserialize_state(Instance *instance, const char *function,
                                                  const uint8_t buffer[], size_t size,
                                                  void **state);

/* For the functions of interfaces or capabilities this FMU does not provide. */
DUBINS_INTERNAL Status instance_unsupported(Instance *instance, const char *function);

#endif
