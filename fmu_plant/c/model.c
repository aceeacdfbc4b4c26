/*
 * Dubins car with a crosswind mismatch: equations, parameters, generators and
 * the exact step. No FMI here; the FMI 2 and FMI 3 layers call these functions.
 */
#include "model.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define PI 3.14159265358979323846

/* The shortest hold of p [s]: far above the tolerance of switch instants. */
#define MIN_P_HOLD 1e-9

/* A communication step may be at most this many holds of p long (with p_amplitude > 0): a
 * doStep splits at most this many switches of p, so its cost is bounded whatever p_hold is. */
#define MAX_HOLDS_PER_STEP 16

/* ---------------------------------------------------------------------------
 * Variables: name, type and role, for checks and messages.
 * ------------------------------------------------------------------------- */

typedef enum { TYPE_FLOAT64, TYPE_INT32 } VariableType;
typedef enum { ROLE_INDEPENDENT, ROLE_INPUT, ROLE_OUTPUT, ROLE_PARAMETER } VariableRole;

typedef struct {
    const char *name;
    VariableType type;
    VariableRole role;
} Variable;

static const Variable VARIABLES[VR_COUNT] = {
    [VR_TIME] = {"time", TYPE_FLOAT64, ROLE_INDEPENDENT},
    [VR_U1] = {"u1", TYPE_FLOAT64, ROLE_INPUT},
    [VR_U2] = {"u2", TYPE_FLOAT64, ROLE_INPUT},
    [VR_P_EXT] = {"p_ext", TYPE_FLOAT64, ROLE_INPUT},
    [VR_X] = {"x", TYPE_FLOAT64, ROLE_OUTPUT},
    [VR_Y] = {"y", TYPE_FLOAT64, ROLE_OUTPUT},
    [VR_X_MEAS] = {"x_meas", TYPE_FLOAT64, ROLE_OUTPUT},
    [VR_Y_MEAS] = {"y_meas", TYPE_FLOAT64, ROLE_OUTPUT},
    [VR_P] = {"p", TYPE_FLOAT64, ROLE_OUTPUT},
    [VR_X0] = {"x0", TYPE_FLOAT64, ROLE_PARAMETER},
    [VR_Y0] = {"y0", TYPE_FLOAT64, ROLE_PARAMETER},
    [VR_P_AMPLITUDE] = {"p_amplitude", TYPE_FLOAT64, ROLE_PARAMETER},
    [VR_P_HOLD] = {"p_hold", TYPE_FLOAT64, ROLE_PARAMETER},
    [VR_NOISE_STD] = {"noise_std", TYPE_FLOAT64, ROLE_PARAMETER},
    [VR_P_SEED] = {"p_seed", TYPE_INT32, ROLE_PARAMETER},
    [VR_NOISE_SEED] = {"noise_seed", TYPE_INT32, ROLE_PARAMETER},
};

static const char *TYPE_NAMES[] = {"Float64 (Real)", "Int32 (Integer)"};

#if defined(__GNUC__)
static int fail(char *message, const char *format, ...) __attribute__((format(printf, 2, 3)));
#endif

/* Write the message and return 1, the error result of every check. */
static int fail(char *message, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(message, DUBINS_MESSAGE_LENGTH, format, args);
    va_end(args);
    return 1;
}

static int check_access(uint32_t vr, VariableType type, char *message) {
    if (vr >= VR_COUNT) {
        return fail(message, "unknown value reference %u", (unsigned)vr);
    }
    if (VARIABLES[vr].type != type) {
        return fail(message, "variable %s (value reference %u) is not of type %s",
                    VARIABLES[vr].name, (unsigned)vr, TYPE_NAMES[type]);
    }
    return 0;
}

static int check_settable(uint32_t vr, int parameters_settable, char *message) {
    const Variable *v = &VARIABLES[vr];
    if (v->role == ROLE_OUTPUT || v->role == ROLE_INDEPENDENT) {
        return fail(message, "variable %s cannot be set: it is %s", v->name,
                    v->role == ROLE_OUTPUT ? "an output" : "the independent variable");
    }
    if (v->role == ROLE_PARAMETER && !parameters_settable) {
        return fail(message, "parameter %s cannot be set after initialization", v->name);
    }
    return 0;
}

/* A parameter defines the start: the state restarts from it (x = x0, y = y0). */
static void restart_after_parameter(DubinsModel *m, uint32_t vr) {
    if (VARIABLES[vr].role == ROLE_PARAMETER) {
        dubins_start(m, m->start_time);
    }
}

/* The admissible range of each Float64 parameter and input. */
static int check_float64_value(uint32_t vr, double value, char *message) {
    const char *name = VARIABLES[vr].name;
    if (!isfinite(value)) {
        return fail(message, "%s = %g is not finite", name, value);
    }
    if (vr == VR_P_HOLD && !(value >= MIN_P_HOLD)) {
        return fail(message, "p_hold = %g s must be >= %g s", value, MIN_P_HOLD);
    }
    if ((vr == VR_NOISE_STD || vr == VR_P_AMPLITUDE) && value < 0.0) {
        return fail(message, "%s = %g must be >= 0", name, value);
    }
    return 0;
}

/* ---------------------------------------------------------------------------
 * Generators. SplitMix64 (Steele, Lea, Flood 2014) is a Weyl sequence passed
 * through a 64-bit finalizer, so its n-th output is computed directly:
 *
 *     z = s + (n + 1) * 0x9E3779B97F4A7C15        (mod 2^64)
 *     z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9
 *     z = (z ^ (z >> 27)) * 0x94D049BB133111EB
 *     output = z ^ (z >> 31)
 *
 * Only unsigned 64-bit arithmetic: the same integers on every platform.
 * The start state of a stream is (stream << 32) | (uint32) seed, with stream 1
 * for the mismatch p and stream 2 for the sensor noise, so equal seeds give
 * independent sequences.
 * ------------------------------------------------------------------------- */

enum { STREAM_MISMATCH = 1, STREAM_NOISE = 2 };

static uint64_t splitmix64_output(uint64_t state, uint64_t n) {
    uint64_t z = state + (n + 1u) * UINT64_C(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static uint64_t stream_state(uint64_t stream, int32_t seed) {
    return (stream << 32) | (uint64_t)(uint32_t)seed;
}

/* The upper 53 bits as a double in [0, 1). */
static double unit_interval(uint64_t bits) { return (double)(bits >> 11) * 0x1p-53; }

/* p_int on hold interval k: a (2 U_k - 1), U_k the k-th uniform of the stream. */
static double mismatch_on_interval(const DubinsModel *m, int64_t k) {
    uint64_t bits = splitmix64_output(stream_state(STREAM_MISMATCH, m->p_seed), (uint64_t)k);
    return m->p_amplitude * (2.0 * unit_interval(bits) - 1.0);
}

/* Two independent standard normals for communication point n (Box-Muller on
 * the outputs 2n and 2n + 1 of the noise stream). */
static void noise_pair(const DubinsModel *m, double *gx, double *gy) {
    uint64_t s = stream_state(STREAM_NOISE, m->noise_seed);
    double ua = 1.0 - unit_interval(splitmix64_output(s, 2u * m->sample)); /* (0, 1] */
    double ub = unit_interval(splitmix64_output(s, 2u * m->sample + 1u));
    double r = sqrt(-2.0 * log(ua));
    *gx = r * cos(2.0 * PI * ub);
    *gy = r * sin(2.0 * PI * ub);
}

/* ---------------------------------------------------------------------------
 * Hold intervals of p: switch k is at start + k p_hold, from the integer k.
 * A switch closer to t than switch_tolerance(t) counts as reached: times that
 * a master computes as k h carry rounding errors of a few ulps, and the output
 * p must announce the value that the coming step will use.
 * ------------------------------------------------------------------------- */

static double switch_time(const DubinsModel *m, int64_t k) {
    return m->start_time + (double)k * m->p_hold;
}

static double switch_tolerance(double t) { return 1e-12 * (1.0 + fabs(t)); }

/* The k with switch_time(k) <= t + tolerance < switch_time(k + 1). */
static int64_t hold_interval(const DubinsModel *m, double t) {
    double reached = t + switch_tolerance(t);
    int64_t k = (int64_t)floor((t - m->start_time) / m->p_hold);
    while (switch_time(m, k + 1) <= reached) {
        k++;
    }
    while (k > 0 && switch_time(m, k) > reached) {
        k--;
    }
    return k;
}

static double mismatch_at(const DubinsModel *m, double t) {
    double p_int = m->p_amplitude > 0.0 ? mismatch_on_interval(m, hold_interval(m, t)) : 0.0;
    return p_int + m->p_ext;
}

/* ---------------------------------------------------------------------------
 * Set-up
 * ------------------------------------------------------------------------- */

void dubins_set_defaults(DubinsModel *m) {
    memset(m, 0, sizeof(*m));
    m->x0 = 0.0;
    m->y0 = 0.0;
    m->p_amplitude = 0.0;
    m->p_hold = 1.0;
    m->noise_std = 0.0;
    m->p_seed = 1;
    m->noise_seed = 2;
    dubins_start(m, 0.0);
}

void dubins_start(DubinsModel *m, double start_time) {
    m->start_time = start_time;
    m->time = start_time;
    m->x = m->x0;
    m->y = m->y0;
    m->x_compensation = 0.0;
    m->y_compensation = 0.0;
    m->sample = 0;
}

/* ---------------------------------------------------------------------------
 * Variable access
 * ------------------------------------------------------------------------- */

int dubins_get_float64(const DubinsModel *m, uint32_t vr, double *value, char *message) {
    double gx, gy;
    if (check_access(vr, TYPE_FLOAT64, message)) {
        return 1;
    }
    switch (vr) {
    case VR_TIME: *value = m->time; break;
    case VR_U1: *value = m->u1; break;
    case VR_U2: *value = m->u2; break;
    case VR_P_EXT: *value = m->p_ext; break;
    case VR_X: *value = m->x; break;
    case VR_Y: *value = m->y; break;
    case VR_X_MEAS:
        noise_pair(m, &gx, &gy);
        *value = m->x + m->noise_std * gx;
        break;
    case VR_Y_MEAS:
        noise_pair(m, &gx, &gy);
        *value = m->y + m->noise_std * gy;
        break;
    case VR_P: *value = mismatch_at(m, m->time); break;
    case VR_X0: *value = m->x0; break;
    case VR_Y0: *value = m->y0; break;
    case VR_P_AMPLITUDE: *value = m->p_amplitude; break;
    case VR_P_HOLD: *value = m->p_hold; break;
    case VR_NOISE_STD: *value = m->noise_std; break;
    default: return fail(message, "unknown value reference %u", (unsigned)vr);
    }
    return 0;
}

int dubins_set_float64(DubinsModel *m, uint32_t vr, double value, int parameters_settable,
                       char *message) {
    if (check_access(vr, TYPE_FLOAT64, message) ||
        check_settable(vr, parameters_settable, message) ||
        check_float64_value(vr, value, message)) {
        return 1;
    }
    switch (vr) {
    case VR_U1: m->u1 = value; break;
    case VR_U2: m->u2 = value; break;
    case VR_P_EXT: m->p_ext = value; break;
    case VR_X0: m->x0 = value; break;
    case VR_Y0: m->y0 = value; break;
    case VR_P_AMPLITUDE: m->p_amplitude = value; break;
    case VR_P_HOLD: m->p_hold = value; break;
    case VR_NOISE_STD: m->noise_std = value; break;
    default: return fail(message, "unknown value reference %u", (unsigned)vr);
    }
    restart_after_parameter(m, vr);
    return 0;
}

int dubins_get_int32(const DubinsModel *m, uint32_t vr, int32_t *value, char *message) {
    if (check_access(vr, TYPE_INT32, message)) {
        return 1;
    }
    *value = vr == VR_P_SEED ? m->p_seed : m->noise_seed;
    return 0;
}

int dubins_set_int32(DubinsModel *m, uint32_t vr, int32_t value, int parameters_settable,
                     char *message) {
    if (check_access(vr, TYPE_INT32, message) || check_settable(vr, parameters_settable, message)) {
        return 1;
    }
    if (vr == VR_P_SEED) {
        m->p_seed = value;
    } else {
        m->noise_seed = value;
    }
    restart_after_parameter(m, vr);
    return 0;
}

/* ---------------------------------------------------------------------------
 * The exact step
 * ------------------------------------------------------------------------- */

/* sum += v with Kahan's compensated summation: the rounding error of thousands
 * of steps stays within an ulp or two, so results agree across step sizes. */
static void add_compensated(double *sum, double *compensation, double v) {
    double corrected = v - *compensation;
    double t = *sum + corrected;
    *compensation = (t - *sum) - corrected;
    *sum = t;
}

/* x += dt u1 cos u2, y += dt u1 (1 + p) sin u2: exact for inputs and p held. */
static void advance(DubinsModel *m, double dt, double cos_u2, double sin_u2, double p) {
    add_compensated(&m->x, &m->x_compensation, dt * m->u1 * cos_u2);
    add_compensated(&m->y, &m->y_compensation, dt * m->u1 * (1.0 + p) * sin_u2);
}

/* Two communication points closer than this are the same instant. */
static double time_tolerance(double t) { return 1e-9 * (1.0 + fabs(t)); }

int dubins_do_step(DubinsModel *m, double current_time, double h, char *message) {
    double t_end = current_time + h;
    double cos_u2 = cos(m->u2), sin_u2 = sin(m->u2);
    if (!isfinite(current_time) || !isfinite(h) || !(h > 0.0)) {
        return fail(message, "communication step size %g at t = %g must be finite and > 0", h,
                    current_time);
    }
    if (fabs(current_time - m->time) > time_tolerance(m->time)) {
        return fail(message,
                    "current communication point %.17g s differs from the FMU time %.17g s",
                    current_time, m->time);
    }
    if (m->p_amplitude > 0.0) {
        /* Segments between switches; durations are taken from h, not from
         * differences of absolute times, which lose digits late in a run. */
        double remaining = h;
        int64_t k = hold_interval(m, current_time);
        if ((t_end - m->start_time) / m->p_hold > 1e15) {
            return fail(message, "p_hold = %g s is too small for t = %g s", m->p_hold, t_end);
        }
        if (h > MAX_HOLDS_PER_STEP * m->p_hold) {
            return fail(message,
                        "a communication step of %g s is longer than %d times p_hold = %g s: p "
                        "would switch more than %d times inside it (use p_hold >= step / %d)",
                        h, MAX_HOLDS_PER_STEP, m->p_hold, MAX_HOLDS_PER_STEP, MAX_HOLDS_PER_STEP);
        }
        while (remaining > 0.0) {
            double next_switch = switch_time(m, k + 1);
            double dt = remaining;
            if (next_switch + switch_tolerance(next_switch) < t_end) {
                dt = fmin(next_switch - (t_end - remaining), remaining);
            }
            advance(m, dt, cos_u2, sin_u2, mismatch_on_interval(m, k) + m->p_ext);
            remaining -= dt;
            k++;
        }
    } else {
        advance(m, h, cos_u2, sin_u2, m->p_ext);
    }
    m->time = t_end;
    m->sample++;
    return 0;
}

/* ---------------------------------------------------------------------------
 * Serialization, format version 2 (all integers little-endian):
 *
 *     bytes 0..3   "DUBS"
 *     bytes 4..7   format version (uint32)
 *     bytes 8..11  the owner's word (uint32): the instance stores its mode there
 *     then each Float64 field of DUBINS_FLOAT64_FIELDS as its IEEE 754 bits
 *     (uint64), each Int32 field of DUBINS_INT32_FIELDS (int32 as uint32),
 *     and the communication point index `sample` (uint64).
 * ------------------------------------------------------------------------- */

#define DUBINS_STATE_FORMAT_VERSION 2u
#define HEADER_SIZE 12u

/* clang-format off */
#define DUBINS_FLOAT64_FIELDS(X) \
    X(x0) X(y0) X(p_amplitude) X(p_hold) X(noise_std) \
    X(u1) X(u2) X(p_ext) \
    X(start_time) X(time) X(x) X(y) X(x_compensation) X(y_compensation)
/* clang-format on */
#define DUBINS_INT32_FIELDS(X) X(p_seed) X(noise_seed)

#define COUNT_FIELD(name) +1
static const size_t N_FLOAT64_FIELDS = 0 DUBINS_FLOAT64_FIELDS(COUNT_FIELD);
static const size_t N_INT32_FIELDS = 0 DUBINS_INT32_FIELDS(COUNT_FIELD);

static const uint8_t MAGIC[4] = {'D', 'U', 'B', 'S'};

static uint8_t *put_uint(uint8_t *out, uint64_t value, int n_bytes) {
    int i;
    for (i = 0; i < n_bytes; i++) {
        out[i] = (uint8_t)(value >> (8 * i));
    }
    return out + n_bytes;
}

static const uint8_t *get_uint(const uint8_t *in, uint64_t *value, int n_bytes) {
    int i;
    *value = 0;
    for (i = 0; i < n_bytes; i++) {
        *value |= (uint64_t)in[i] << (8 * i);
    }
    return in + n_bytes;
}

static uint64_t float64_bits(double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof(bits));
    return bits;
}

static double bits_float64(uint64_t bits) {
    double value;
    memcpy(&value, &bits, sizeof(value));
    return value;
}

size_t dubins_serialized_size(void) {
    return HEADER_SIZE + 8 * N_FLOAT64_FIELDS + 4 * N_INT32_FIELDS + 8;
}

void dubins_serialize(const DubinsModel *m, uint32_t owner, uint8_t *buffer) {
    uint8_t *out = buffer;
    memcpy(out, MAGIC, sizeof(MAGIC));
    out = put_uint(out + sizeof(MAGIC), DUBINS_STATE_FORMAT_VERSION, 4);
    out = put_uint(out, owner, 4);
#define PUT_FLOAT64(name) out = put_uint(out, float64_bits(m->name), 8);
#define PUT_INT32(name) out = put_uint(out, (uint32_t)m->name, 4);
    DUBINS_FLOAT64_FIELDS(PUT_FLOAT64)
    DUBINS_INT32_FIELDS(PUT_INT32)
    put_uint(out, m->sample, 8);
}

/* A deserialized state must satisfy what the setters enforce. */
static int check_state(const DubinsModel *m, char *message) {
#define CHECK_FINITE(name)                                                                         \
    if (!isfinite(m->name))                                                                        \
        return fail(message, "serialized state: " #name " is not finite");
    DUBINS_FLOAT64_FIELDS(CHECK_FINITE)
    if (check_float64_value(VR_P_HOLD, m->p_hold, message) ||
        check_float64_value(VR_P_AMPLITUDE, m->p_amplitude, message) ||
        check_float64_value(VR_NOISE_STD, m->noise_std, message)) {
        return 1;
    }
    if (m->time < m->start_time) {
        return fail(message, "serialized state: time %g s is before the start time %g s", m->time,
                    m->start_time);
    }
    return 0;
}

int dubins_deserialize(DubinsModel *m, uint32_t *owner, const uint8_t *buffer, size_t size,
                       char *message) {
    DubinsModel restored;
    const uint8_t *in = buffer;
    uint64_t value, owner_word;
    if (size < sizeof(MAGIC) + 4 || memcmp(buffer, MAGIC, sizeof(MAGIC)) != 0) {
        return fail(message, "serialized state is not a DubinsPlant state (bad header)");
    }
    in = get_uint(in + sizeof(MAGIC), &value, 4);
    if (value != DUBINS_STATE_FORMAT_VERSION) {
        return fail(message, "serialized state has format version %u; this FMU reads version %u",
                    (unsigned)value, DUBINS_STATE_FORMAT_VERSION);
    }
    if (size != dubins_serialized_size()) {
        return fail(message, "serialized state has %lu bytes; version %u has %lu",
                    (unsigned long)size, DUBINS_STATE_FORMAT_VERSION,
                    (unsigned long)dubins_serialized_size());
    }
    memset(&restored, 0, sizeof(restored));
    in = get_uint(in, &owner_word, 4);
#define GET_FLOAT64(name)                                                                          \
    in = get_uint(in, &value, 8);                                                                  \
    restored.name = bits_float64(value);
#define GET_INT32(name)                                                                            \
    in = get_uint(in, &value, 4);                                                                  \
    restored.name = (int32_t)(uint32_t)value;
    DUBINS_FLOAT64_FIELDS(GET_FLOAT64)
    DUBINS_INT32_FIELDS(GET_INT32)
    get_uint(in, &restored.sample, 8);
    if (check_state(&restored, message)) {
        return 1;
    }
    *m = restored;
    *owner = (uint32_t)owner_word;
    return 0;
}
