/*
 * Python's float semantics that the controllers' results depend on: round(x), round(x, 3)
 * and repr(x). Only the C library: snprintf prints the exact binary value correctly rounded,
 * strtod reads a decimal correctly rounded.
 */
#include "internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int fail(char *message, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(message, CONTROLLERS_MESSAGE_LENGTH, format, args);
    va_end(args);
    return 1;
}

/* round(x): nearbyint in the default rounding mode rounds halves to even, as Python does. */
double py_round(double x) { return nearbyint(x); }

/* round(x, 3): the decimal with 3 places nearest to the exact value of x (ties to even, which
 * only exact binary values can be), read back. Python's round uses the same two correctly
 * rounded conversions (dtoa mode 3, then strtod). A double's "%.3f" is at most 309 digits. */
double py_round3(double x) {
    char text[400];
    if (!isfinite(x)) {
        return x;
    }
    snprintf(text, sizeof(text), "%.3f", x);
    return strtod(text, NULL);
}

/* The significant digits of |x| correctly rounded to p digits: digits[0..p-1] and the decimal
 * exponent e of the first one (|x| ~ d.ddd 10^e). */
static void rounded_digits(double x, int p, char *digits, int *exponent) {
    char text[48];
    int i = 0, j = 0;
    snprintf(text, sizeof(text), "%.*e", p - 1, fabs(x));
    for (; text[i] != 'e'; i++) {
        if (text[i] != '.') {
            digits[j++] = text[i];
        }
    }
    digits[j] = '\0';
    *exponent = atoi(text + i + 1);
}

/* The value of digits 10^(exponent - p + 1). */
static double read_digits(const char *digits, int exponent) {
    char text[48];
    snprintf(text, sizeof(text), "%c.%se%d", digits[0], digits + 1, exponent);
    return strtod(text, NULL);
}

/* Add delta (+1 or -1) to the last of p digits; 0 when the carry or borrow would change the
 * number of digits (such a neighbour would have been found with fewer digits). */
static int step_digits(char *digits, int p, int delta) {
    int i;
    for (i = p - 1; i >= 0; i--) {
        int d = digits[i] - '0' + delta;
        if (d >= 0 && d <= 9) {
            digits[i] = (char)('0' + d);
            return digits[0] != '0';
        }
        digits[i] = delta > 0 ? '0' : '9';
    }
    return 0;
}

/* The shortest digits that read back as |x| > 0, and the nearest to |x| among them (Python's
 * dtoa mode 0). For p = 1, 2, ...: a p-digit decimal that reads back lies in the interval of
 * reals that round to x, so if any does, one of the two p-digit neighbours of x does: the
 * correctly rounded one (the nearer), else the other. 17 digits always read back. */
static void shortest_digits(double x, char *digits, int *exponent) {
    int p;
    double target = fabs(x);
    for (p = 1; p <= 17; p++) {
        char other[24];
        int e;
        double value;
        rounded_digits(x, p, digits, &e);
        value = read_digits(digits, e);
        if (value == target) {
            *exponent = e;
            return;
        }
        memcpy(other, digits, (size_t)p + 1);
        if (step_digits(other, p, value > target ? -1 : 1) && read_digits(other, e) == target) {
            memcpy(digits, other, (size_t)p + 1);
            *exponent = e;
            return;
        }
    }
    rounded_digits(x, 17, digits, exponent);
}

/* float.__repr__: the shortest digits, in fixed notation for decimal exponents in [-4, 16)
 * ("0.0001", "1234.5", "1000000000000000.0"), with ".0" after an integral value; otherwise as
 * d.ddde+XX with at least two exponent digits ("1e-05", "1e+16", "-1.5e+300"). */
int py_repr(double x, char out[PY_REPR_SIZE]) {
    char digits[24];
    int exponent, n, i, length = 0;
    if (x == 0.0) {
        return snprintf(out, PY_REPR_SIZE, "%s", signbit(x) ? "-0.0" : "0.0");
    }
    shortest_digits(x, digits, &exponent);
    n = (int)strlen(digits);
    while (n > 1 && digits[n - 1] == '0') {
        digits[--n] = '\0';
    }
    if (signbit(x)) {
        out[length++] = '-';
    }
    if (exponent < -4 || exponent >= 16) {
        out[length++] = digits[0];
        if (n > 1) {
            out[length++] = '.';
            for (i = 1; i < n; i++) {
                out[length++] = digits[i];
            }
        }
        length += snprintf(out + length, (size_t)(PY_REPR_SIZE - length), "e%c%02d",
                           exponent < 0 ? '-' : '+', abs(exponent));
        return length;
    }
    if (exponent < 0) { /* 0.000ddd */
        out[length++] = '0';
        out[length++] = '.';
        for (i = 0; i < -exponent - 1; i++) {
            out[length++] = '0';
        }
        for (i = 0; i < n; i++) {
            out[length++] = digits[i];
        }
    } else if (exponent + 1 < n) { /* ddd.ddd */
        for (i = 0; i < n; i++) {
            if (i == exponent + 1) {
                out[length++] = '.';
            }
            out[length++] = digits[i];
        }
    } else { /* ddd000.0 */
        for (i = 0; i < n; i++) {
            out[length++] = digits[i];
        }
        for (i = n; i <= exponent; i++) {
            out[length++] = '0';
        }
        out[length++] = '.';
        out[length++] = '0';
    }
    out[length] = '\0';
    return length;
}
