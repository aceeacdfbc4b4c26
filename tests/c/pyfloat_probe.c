/*
 * Exposes the C controllers' Python float semantics (controllers/c/pyfloat.c: repr, round(x),
 * round(x, 3)) to tests/test_native_controllers.py, which compares them with Python's own on
 * many values.
 */
#include "internal.h"

#define PROBE __attribute__((visibility("default")))

PROBE int probe_repr(double x, char *out);
PROBE double probe_round3(double x);
PROBE double probe_round(double x);

int probe_repr(double x, char *out) { return py_repr(x, out); }
double probe_round3(double x) { return py_round3(x); }
double probe_round(double x) { return py_round(x); }
