/*
 * A bounded text writer for the two JSON strings of the log contract, with numbers written
 * as Python's json.dumps writes them (floats by float.__repr__).
 */
#include "internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void text_start(Text *text, char *data, size_t capacity) {
    text->data = data;
    text->capacity = capacity;
    text->length = 0;
    text->overflow = 0;
    if (capacity > 0) {
        data[0] = '\0';
    }
}

void text_add(Text *text, const char *s) {
    size_t n = strlen(s);
    if (text->overflow || text->length + n + 1 > text->capacity) {
        text->overflow = 1;
        return;
    }
    memcpy(text->data + text->length, s, n + 1);
    text->length += n;
}

void text_int(Text *text, long value) {
    char digits[24];
    snprintf(digits, sizeof(digits), "%ld", value);
    text_add(text, digits);
}

/* json.dumps of a float: NaN, Infinity and -Infinity for the non-finite, else repr. */
void text_float(Text *text, double value) {
    char repr[PY_REPR_SIZE];
    if (isnan(value)) {
        text_add(text, "NaN");
    } else if (isinf(value)) {
        text_add(text, value > 0.0 ? "Infinity" : "-Infinity");
    } else {
        py_repr(value, repr);
        text_add(text, repr);
    }
}
