/*
 * The FMU instance shared by the FMI 2.0 and FMI 3.0 layers.
 */
#include "instance.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

static void emit(const Instance *instance, Status status, const char *function, const char *text) {
    char message[DUBINS_MESSAGE_LENGTH + 64];
    if (instance->emit != NULL && instance->logger != NULL) {
        snprintf(message, sizeof(message), "%s: %s", function, text);
        instance->emit(instance, status, status == STATUS_OK ? "logStatusOK" : "logStatusError",
                       message);
    }
}

Status instance_error(Instance *instance, const char *function, const char *message) {
    if (instance == NULL) {
        return STATUS_ERROR;
    }
    instance->mode = MODE_ERROR;
    emit(instance, STATUS_ERROR, function, message);
    return STATUS_ERROR;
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
    instance->logging_on = logging_on;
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

Status instance_set_debug_logging(Instance *instance, int logging_on) {
    if (instance == NULL) {
        return STATUS_ERROR;
    }
    instance->logging_on = logging_on;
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
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *instance, const char *function) {
    if (instance_check(instance, function, MODE_INITIALIZATION) != STATUS_OK) {
        return STATUS_ERROR;
    }
    dubins_start(&instance->model, instance->model.start_time);
    instance->mode = MODE_STEP;
    return STATUS_OK;
}

Status instance_terminate(Instance *instance, const char *function) {
    if (instance_check(instance, function, MODE_INITIALIZATION | MODE_STEP) != STATUS_OK) {
        return STATUS_ERROR;
    }
    instance->mode = MODE_TERMINATED;
    return STATUS_OK;
}

Status instance_reset(Instance *instance, const char *function) {
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    dubins_set_defaults(&instance->model);
    instance->mode = MODE_INSTANTIATED;
    return STATUS_OK;
}

/* Parameters are settable before the end of initialization; the start state
 * follows them (x(start) = x0, y(start) = y0). */
static int parameters_settable(const Instance *instance) {
    return instance->mode == MODE_INSTANTIATED || instance->mode == MODE_INITIALIZATION;
}

static void after_set(Instance *instance) {
    if (parameters_settable(instance)) {
        dubins_start(&instance->model, instance->model.start_time);
    }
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
    after_set(instance);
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
    after_set(instance);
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

Status instance_do_step(Instance *instance, const char *function, double current_time, double h) {
    char message[DUBINS_MESSAGE_LENGTH];
    if (instance_check(instance, function, MODE_STEP) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (dubins_do_step(&instance->model, current_time, h, message)) {
        return instance_error(instance, function, message);
    }
    return STATUS_OK;
}

/* An FMU state is a heap copy of the model. */
#define STATE_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP | MODE_TERMINATED)

static Status allocate_state(Instance *instance, const char *function, void **state) {
    if (*state == NULL) {
        *state = calloc(1, sizeof(DubinsModel));
        if (*state == NULL) {
            return instance_error(instance, function, "out of memory");
        }
    }
    return STATUS_OK;
}

Status instance_get_state(Instance *instance, const char *function, void **state) {
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK ||
        allocate_state(instance, function, state) != STATUS_OK) {
        return STATUS_ERROR;
    }
    memcpy(*state, &instance->model, sizeof(DubinsModel));
    return STATUS_OK;
}

Status instance_set_state(Instance *instance, const char *function, const void *state) {
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK) {
        return STATUS_ERROR;
    }
    memcpy(&instance->model, state, sizeof(DubinsModel));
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
    dubins_serialize((const DubinsModel *)state, buffer);
    return STATUS_OK;
}

Status instance_deserialize_state(Instance *instance, const char *function, const uint8_t buffer[],
                                  size_t size, void **state) {
    char message[DUBINS_MESSAGE_LENGTH];
    DubinsModel restored;
    if (instance_check(instance, function, STATE_MODES) != STATUS_OK ||
        check_pointer(instance, function, buffer, "serializedState") != STATUS_OK ||
        check_pointer(instance, function, state, "FMUstate") != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (dubins_deserialize(&restored, buffer, size, message)) {
        return instance_error(instance, function, message);
    }
    if (allocate_state(instance, function, state) != STATUS_OK) {
        return STATUS_ERROR;
    }
    memcpy(*state, &restored, sizeof(DubinsModel));
    return STATUS_OK;
}

Status instance_unsupported(Instance *instance, const char *function) {
    if (instance_check(instance, function, ANY_MODE) != STATUS_OK) {
        return STATUS_ERROR;
    }
    return instance_error(instance, function, "not supported by this co-simulation FMU");
}
