/*
 * broadbench_plugin.h — the C ABI of broadbench filter plugins (ABI version 1).
 *
 * A plugin is one C (or C++) file or shared library exporting three functions:
 *
 *   const bb_plugin_info *broadbench_plugin_info(void);
 *       What the filter is: ABI version, float precision, state size, parameters.
 *   int broadbench_init(void *state, const double *params, double rate, const double q0[4],
 *                       const double gyr[3], const double acc[3], const double mag[3]);
 *       Called once per (setting, trial) with a zeroed, 16-byte aligned state buffer of
 *       info->state_size bytes, the parameter vector (info->n_params values, in the declared order),
 *       the sampling rate in Hz, the published initial orientation q0 (sensor-to-ENU, w first; the
 *       built-in filters start from it) and the first sample in float64. Return 0, or a nonzero
 *       code to fail the cell ("broadbench_init returned CODE").
 *   void broadbench_step(void *state, const bb_real gyr[3], const bb_real acc[3],
 *                        const bb_real mag[3], double q_out[4]);
 *       Called for every sample, the first included: gyroscope rad/s, accelerometer m/s²,
 *       magnetometer µT (sensor frame), cast to bb_real. Write the orientation after this sample to
 *       q_out: sensor-to-ENU (v_E = q ⊗ v_S ⊗ q*), [w, x, y, z], unit norm. A NaN/Inf or non-unit
 *       quaternion (|‖q‖ − 1| > 0.01) fails the cell, naming the sample.
 *
 * Precision: define BROADBENCH_REAL as float before including this header for a float32 step
 * (samples are cast from float64 once per trial); the default is double.
 *
 * Threads: cells run in parallel on all cores, each on its own state buffer. Keep all mutable
 * state in the buffer (no globals, no static locals that change).
 *
 * Loading a plugin runs its code with your permissions, as a Python plugin does: only load
 * sources and libraries you trust. broadbench never loads a library named by a results store
 * or a report.
 *
 * Minimal example (a gyroscope-only strapdown filter, float64):
 *
 *   #include "broadbench_plugin.h"
 *   #include <math.h>
 *   typedef struct { double q[4], dt; } state_t;
 *   static const bb_param params[] = {{"gain", 1.0, 0.0, 10.0, "", "scales the gyroscope", 0, 0, NULL}};
 *   BROADBENCH_PLUGIN_INFO(params, sizeof(state_t), 9, "strapdown, scaled");
 *   int broadbench_init(void *s, const double *p, double rate, const double q0[4],
 *                       const double g[3], const double a[3], const double m[3]) { ... return 0; }
 *   void broadbench_step(void *s, const bb_real g[3], const bb_real a[3], const bb_real m[3],
 *                        double q[4]) { ... }
 */
#ifndef BROADBENCH_PLUGIN_H
#define BROADBENCH_PLUGIN_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BROADBENCH_PLUGIN_ABI 1
#define BROADBENCH_MAX_PARAMS 16

#ifndef BROADBENCH_REAL
#define BROADBENCH_REAL double
#endif
typedef BROADBENCH_REAL bb_real;

/* bb_param.flags */
#define BB_PARAM_LOG 1u /* searched on a logarithmic scale (lower bound must be > 0) */

typedef struct {
    const char *name;        /* identifier used by --param NAME=VALUE */
    double default_value;    /* must lie within [lower, upper] */
    double lower, upper;     /* inclusive bounds; may be -INFINITY / INFINITY */
    const char *unit;        /* e.g. "rad/s"; "" or NULL when unitless */
    const char *doc;         /* one line, or NULL */
    uint32_t flags;          /* BB_PARAM_LOG or 0 */
    uint32_t n_grid;         /* number of values in grid (0: none) */
    const double *grid;      /* the default search grid of this parameter, or NULL */
} bb_param;

typedef struct {
    uint32_t abi_version;    /* BROADBENCH_PLUGIN_ABI */
    uint32_t real_size;      /* sizeof(bb_real): 4 float32 step, 8 float64 step */
    uint32_t dims;           /* 9: uses gyr+acc+mag; 6: gyr+acc (heading relative to the start) */
    uint32_t n_params;       /* at most BROADBENCH_MAX_PARAMS */
    const bb_param *params;  /* n_params entries */
    size_t state_size;       /* bytes of state per run, at most 1 MiB */
    const char *description; /* one line, or NULL */
} bb_plugin_info;

#if defined(_WIN32)
#define BROADBENCH_EXPORT __declspec(dllexport)
#else
#define BROADBENCH_EXPORT __attribute__((visibility("default")))
#endif

BROADBENCH_EXPORT const bb_plugin_info *broadbench_plugin_info(void);
BROADBENCH_EXPORT int broadbench_init(void *state, const double *params, double rate, const double q0[4],
                                      const double gyr[3], const double acc[3], const double mag[3]);
BROADBENCH_EXPORT void broadbench_step(void *state, const bb_real gyr[3], const bb_real acc[3], const bb_real mag[3],
                                       double q_out[4]);

/* Defines broadbench_plugin_info() from a static bb_param array, the state size, dims (9 or 6)
 * and a description. */
#define BROADBENCH_PLUGIN_INFO(params_array, state_bytes, dims_, description_)                              \
    const bb_plugin_info *broadbench_plugin_info(void) {                                                    \
        static const bb_plugin_info info = {BROADBENCH_PLUGIN_ABI,                                          \
                                            (uint32_t)sizeof(bb_real),                                      \
                                            (dims_),                                                        \
                                            (uint32_t)(sizeof(params_array) / sizeof((params_array)[0])),   \
                                            (params_array),                                                 \
                                            (state_bytes),                                                  \
                                            (description_)};                                                \
        return &info;                                                                                       \
    }

#ifdef __cplusplus
}
#endif

#endif /* BROADBENCH_PLUGIN_H */
