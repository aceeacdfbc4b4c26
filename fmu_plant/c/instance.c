/*
 * The FMU instance shared by the FMI 2.0 and FMI 3.0 layers.
 */
#include "instance.h"

#include "instantiation_token.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CATEGORY_ERRORS "logStatusError"
#define CATEGORY_EVENTS "logEvents"

static const char *mode_name(Mode mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_STEP: return "step mode";
    case MODE_TERMINATED: return "terminated";
    case MODE_ERROR: return "the error state left by a failed call (reset or free the instance)";
    }
    return "unknown";
}

static void emit(const Instance *instance, Status status, const char *category,
                 const char *function, const char *text) {
    char message[DUBINS_MESSAGE_LENGTH + 64];
    if (instance->emit != NULL && instance->logger != NULL) {
        snprintf(message, sizeof(message), "%s: %s", function, text);
        instance->emit(instance, status, category, message);
    }
}

Status instance_error(Instance *instance, const char *function, const char *message) {
    if (instance == NULL) {
        return STATUS_ERROR;
    }
    instance->mode = MODE_ERROR;
    if (instance->log_errors) {
        emit(instance, STATUS_ERROR, CATEGORY_ERRORS, function, message);
    }
    return STATUS_ERROR;
}

#if defined(__GNUC__)
static void log_event(const Instance *instance, const char *function, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
#endif

/* An informative message, in category logEvents: only while it is switched on. */
static void log_event(const Instance *instance, const char *function, const char *format, ...) {
    char message[DUBINS_MESSAGE_LENGTH];
    va_list args;
    if (!instance->log_events) {
        return;
    }
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    emit(instance, STATUS_OK, CATEGORY_EVENTS, function, message);
}

Status instance_check(Instance *instance, const char *function, unsigned modes) {
    char message[DUBINS_MESSAGE_LENGTH];
    if (instance == NULL) {
        return STATUS_ERROR;
    }
    if (!((unsigned)instance->mode & modes)) {
        snprintf(message, sizeof(message), "not allowed in %s", mode_name(instance->mode));
        return instance_error(instance, function, message);
    }
    return STATUS_OK;
}

static Status check_pointer(Instance *instance, const char *function, const void *pointer,
                            const char *argument) {
    char message[DUBINS_MESSAGE_LENGTH];
    if (pointer == NULL) {
        snprintf(message, sizeof(message), "argument %s is a null pointer", argument);
        return instance_error(instance, function, message);
    }
    return STATUS_OK;
}

/* Mode check, then the two array arguments of a getter or setter. */
static Status check_access(Instance *instance, const char *function, unsigned modes,
                           const uint32_t vr[], size_t nvr, const void *values) {
    if (instance_check(instance, function, modes) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (nvr == 0) {
        return STATUS_OK;
    }
    if (check_pointer(instance, function, vr, "valueReferences") != STATUS_OK ||
        check_pointer(instance, function, values, "values") != STATUS_OK) {
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

Instance *instance_create(const char *function, const char *name, const char *token, int logging_on,
                          void *environment, GenericCallback logger, Emit emit_function) {
    Instance probe, *instance;
    char probe_name[64];
    snprintf(probe_name, sizeof(probe_name), "%s", name != NULL ? name : "?");
    memset(&probe, 0, sizeof(probe));
    probe.name = probe_name;
    probe.emit = emit_function;
    probe.environment = environment;
    probe.logger = logger;
    probe.log_errors = 1;
    if (name == NULL || name[0] == '\0') {
        instance_error(&probe, function, "instanceName is missing");
        return NULL;
    }
    if (token == NULL || strcmp(token, DUBINS_INSTANTIATION_TOKEN) != 0) {
        instance_error(&probe, function,
                       "instantiation token (GUID) does not match " DUBINS_INSTANTIATION_TOKEN);
        return NULL;
    }
    instance = (Instance *)calloc(1, sizeof(Instance));
    if (instance == NULL) {
        instance_error(&probe, function, "out of memory");
        return NULL;
    }
    instance->name = (char *)malloc(strlen(name) + 1);
    if (instance->name == NULL) {
        free(instance);
        instance_error(&probe, function, "out of memory");
        return NULL;
    }
    strcpy(instance->name, name);
    instance->log_errors = 1;
    instance->log_events = logging_on != 0;
    instance->emit = emit_function;
    instance->environment = environment;
    instance->logger = logger;
    instance->mode = MODE_INSTANTIATED;
    dubins_set_defaults(&instance->model);
    return instance;
}

void instance_free(Instance *instance) {
    if (instance != NULL) {
        free(instance->name);
        free(instance);
    }
}

Status instance_set_debug_logging(Instance *instance, const char *function, int logging_on,
                                  size_t n_categories, const char *const categories[]) {
    char message[DUBINS_MESSAGE_LENGTH];
    size_t i;
    int errors, events;
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (n_categories == 0) { /* all debug messages; errors are no debug messages */
        instance->log_events = logging_on != 0;
        return STATUS_OK;
    }
    if (categories == NULL) {
        return instance_error(instance, function, "argument categories is a null pointer");
    }
    errors = instance->log_errors;
    events = instance->log_events;
    for (i = 0; i < n_categories; i++) {
        if (categories[i] != NULL && strcmp(categories[i], CATEGORY_ERRORS) == 0) {
            errors = logging_on != 0;
        } else if (categories[i] != NULL && strcmp(categories[i], CATEGORY_EVENTS) == 0) {
            events = logging_on != 0;
        } else {
            snprintf(message, sizeof(message),
                     "unknown log category \"%s\" (this FMU has " CATEGORY_ERRORS
                     " and " CATEGORY_EVENTS ")",
                     categories[i] != NULL ? categories[i] : "(null)");
            return instance_error(instance, function, message);
        }
    }
    instance->log_errors = errors;
    instance->log_events = events;
    return STATUS_OK;
}

Status instance_setup_experiment(Instance *instance, const char *function, double start_time) {
    char message[DUBINS_MESSAGE_LENGTH];
    if (instance_check(instance, function, MODE_INSTANTIATED) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (!isfinite(start_time)) {
        snprintf(message, sizeof(message), "startTime = %g is not finite", start_time);
        return instance_error(instance, function, message);
    }
    dubins_start(&instance->model, start_time);
    return STATUS_OK;
}

Status instance_enter_initialization(Instance *instance, const char *function) {
    if (instance_check(instance, function, MODE_INSTANTIATED) != STATUS_OK) {
        return STATUS_ERROR;
    }
    dubins_start(&instance->model, instance->model.start_time);
    instance->mode = MODE_INITIALIZATION;
    log_event(instance, function, "initialization from t = %g s", instance->model.start_time);
    return STATUS_OK;
}

/* The state is the start state that the parameters set in initialization
 * define, or the FMU state that the host set during initialization. */
Status instance_exit_initialization(Instance *instance, const char *function) {
    if (instance_check(instance, function, MODE_INITIALIZATION) != STATUS_OK) {
        return STATUS_ERROR;
    }
    instance->mode = MODE_STEP;
    log_event(instance, function, "step mode at t = %g s, x = %g m, y = %g m",
              instance->model.time, instance->model.x, instance->model.y);
    return STATUS_OK;
}

Status instance_terminate(Instance *instance, const char *function) {
    if (instance_check(instance, function, MODE_INITIALIZATION | MODE_STEP) != STATUS_OK) {
        return STATUS_ERROR;
    }
    instance->mode = MODE_TERMINATED;
    log_event(instance, function, "terminated at t = %g s", instance->model.time);
    return STATUS_OK;
}

Status instance_reset(Instance *instance, const char *function) {
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    dubins_set_defaults(&instance->model);
    instance->mode = MODE_INSTANTIATED;
    log_event(instance, function, "reset to the defaults");
    return STATUS_OK;
}

/* Parameters are settable before the end of initialization; the model
 * restarts its state from them (x(start) = x0, y(start) = y0). */
static int parameters_settable(const Instance *instance) {
    return instance->mode == MODE_INSTANTIATED || instance->mode == MODE_INITIALIZATION;
}

#define SETTABLE_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)

Status instance_get_float64(Instance *instance, const char *function, const uint32_t vr[],
                            size_t nvr, double values[]) {
    char message[DUBINS_MESSAGE_LENGTH];
    size_t i;
    if (check_access(instance, function, ANY_MODE, vr, nvr, values) != STATUS_OK) {
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (dubins_get_float64(&instance->model, vr[i], &values[i], message)) {
            return instance_error(instance, function, message);
        }
    }
    return STATUS_OK;
}

Status instance_set_float64(Instance *instance, const char *function, const uint32_t vr[],
                            size_t nvr, const double values[]) {
    char message[DUBINS_MESSAGE_LENGTH];
    size_t i;
    if (check_access(instance, function, SETTABLE_MODES, vr, nvr, values) != STATUS_OK) {
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (dubins_set_float64(&instance->model, vr[i], values[i], parameters_settable(instance),
                               message)) {
            return instance_error(instance, function, message);
        }
    }
    return STATUS_OK;
}

Status instance_get_int32(Instance *instance, const char *function, const uint32_t vr[], size_t nvr,
                          int32_t values[]) {
    char message[DUBINS_MESSAGE_LENGTH];
    size_t i;
    if (check_access(instance, function, ANY_MODE, vr, nvr, values) != STATUS_OK) {
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (dubins_get_int32(&instance->model, vr[i], &values[i], message)) {
            return instance_error(instance, function, message);
        }
    }
    return STATUS_OK;
}

Status instance_set_int32(Instance *instance, const char *function, const uint32_t vr[], size_t nvr,
                          const int32_t values[]) {
    char message[DUBINS_MESSAGE_LENGTH];
    size_t i;
    if (check_access(instance, function, SETTABLE_MODES, vr, nvr, values) != STATUS_OK) {
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (dubins_set_int32(&instance->model, vr[i], values[i], parameters_settable(instance),
                             message)) {
            return instance_error(instance, function, message);
        }
    }
    return STATUS_OK;
}

Status instance_no_variables_of_type(Instance *instance, const char *function, const char *type,
                                     const uint32_t vr[], size_t nvr) {
    char message[DUBINS_MESSAGE_LENGTH];
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (nvr == 0) {
        return STATUS_OK;
    }
    if (check_pointer(instance, function, vr, "valueReferences") != STATUS_OK) {
        return STATUS_ERROR;
    }
    snprintf(message, sizeof(message), "value reference %u is not a variable of type %s",
             (unsigned)vr[0], type);
    return instance_error(instance, function, message);
}

static double mismatch(const Instance *instance) {
    double p = 0.0;
    char message[DUBINS_MESSAGE_LENGTH];
    dubins_get_float64(&instance->model, VR_P, &p, message);
    return p;
}

Status instance_do_step(Instance *instance, const char *function, double current_time, double h) {
    char message[DUBINS_MESSAGE_LENGTH];
    double p_before;
    if (instance_check(instance, function, MODE_STEP) != STATUS_OK) {
        return STATUS_ERROR;
    }
    p_before = instance->log_events ? mismatch(instance) : 0.0;
    if (dubins_do_step(&instance->model, current_time, h, message)) {
        return instance_error(instance, function, message);
    }
    if (instance->log_events && mismatch(instance) != p_before) {
        log_event(instance, function, "p = %.17g for the step from t = %.17g s",
                  mismatch(instance), instance->model.time);
    }
    return STATUS_OK;
}

/* An FMU state is a heap copy of the model with the mode it was taken in: it
 * is the FMU's internal status information too, so a state set into a fresh
 * instance resumes where it was taken. */
typedef struct {
    DubinsModel model;
    Mode mode;
} StoredState;

#define STATE_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_TERMINATED)

static Status allocate_state(Instance *instance, const char *function, void **state) {
    if (*state == NULL) {
        *state = calloc(1, sizeof(StoredState));
        if (*state == NULL) {
            return instance_error(instance, function, "out of memory");
        }
    }
    return STATUS_OK;
}

Status instance_get_state(Instance *instance, const char *function, void **state) {
    StoredState *stored;
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK ||
        allocate_state(instance, function, state) != STATUS_OK) {
        return STATUS_ERROR;
    }
    stored = (StoredState *)*state;
    stored->model = instance->model;
    stored->mode = instance->mode;
    return STATUS_OK;
}

/* Allowed in every mode, the error state included (the host restarts from a
 * formerly stored state). The instance takes the stored mode, except during
 * initialization, which the host ends with exitInitializationMode as usual. */
Status instance_set_state(Instance *instance, const char *function, const void *state) {
    const StoredState *stored = (const StoredState *)state;
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK) {
        return STATUS_ERROR;
    }
    instance->model = stored->model;
    if (instance->mode != MODE_INITIALIZATION) {
        instance->mode = stored->mode;
    }
    log_event(instance, function, "state set: t = %g s, x = %g m, y = %g m, %s",
              instance->model.time, instance->model.x, instance->model.y,
              mode_name(instance->mode));
    return STATUS_OK;
}

Status instance_free_state(Instance *instance, const char *function, void **state) {
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (state != NULL) {
        free(*state);
        *state = NULL;
    }
    return STATUS_OK;
}

Status instance_serialized_state_size(Instance *instance, const char *function, const void *state,
                                      size_t *size) {
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK ||
        check_pointer(instance, function, size, "size") != STATUS_OK) {
        return STATUS_ERROR;
    }
    *size = dubins_serialized_size();
    return STATUS_OK;
}

Status instance_serialize_state(Instance *instance, const char *function, const void *state,
                                uint8_t buffer[], size_t size) {
    char message[DUBINS_MESSAGE_LENGTH];
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK ||
        check_pointer(instance, function, buffer, "serializedState") != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (size < dubins_serialized_size()) {
        snprintf(message, sizeof(message),
                 "buffer of %lu bytes is smaller than the state (%lu bytes)", (unsigned long)size,
                 (unsigned long)dubins_serialized_size());
        return instance_error(instance, function, message);
    }
    dubins_serialize(&((const StoredState *)state)->model,
                     (uint32_t)((const StoredState *)state)->mode, buffer);
    return STATUS_OK;
}

Status instance_deserialize_state(Instance *instance, const char *function, const uint8_t buffer[],
                                  size_t size, void **state) {
    char message[DUBINS_MESSAGE_LENGTH];
    StoredState restored;
    uint32_t mode;
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, buffer, "serializedState") != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (dubins_deserialize(&restored.model, &mode, buffer, size, message)) {
        return instance_error(instance, function, message);
    }
    if (mode != MODE_INSTANTIATED && mode != MODE_INITIALIZATION && mode != MODE_STEP &&
        mode != MODE_TERMINATED) {
        snprintf(message, sizeof(message), "serialized state: mode %u is not a mode of a state",
                 (unsigned)mode);
        return instance_error(instance, function, message);
    }
    restored.mode = (Mode)mode;
    if (allocate_state(instance, function, state) != STATUS_OK) {
        return STATUS_ERROR;
    }
    *(StoredState *)*state = restored;
    return STATUS_OK;
}

Status instance_unsupported(Instance *instance, const char *function) {
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    return instance_error(instance, function, "not supported by this co-simulation FMU");
}
