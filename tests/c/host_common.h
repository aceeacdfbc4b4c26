/*
 * What the test hosts share: the FMI 2.0 callbacks, symbol lookup that exits when a
 * function is missing, and CALL, which returns 4 from the caller when an FMI call fails.
 */
#ifndef HOST_COMMON_H
#define HOST_COMMON_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <dlfcn.h>

typedef void *Instance;
typedef int (*GetSet)(Instance, const uint32_t[], size_t, double[]);

static void logger2(void *env, const char *name, int status, const char *category,
                    const char *message, ...) {
    (void)env;
    (void)name;
    (void)category;
    fprintf(stderr, "[%d] %s\n", status, message);
}

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void *step_finished;
    void *environment;
} Callbacks2;

static void *symbol(void *library, const char *name) {
    void *found = dlsym(library, name);
    if (found == NULL) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return found;
}

#define CALL(expression)                                                                           \
    do {                                                                                           \
        if ((expression) != 0) {                                                                   \
            fprintf(stderr, "failed: %s\n", #expression);                                          \
            return 4;                                                                              \
        }                                                                                          \
    } while (0)

#endif
