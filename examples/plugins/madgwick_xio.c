/*
 * x-io's MadgwickAHRS.c (Algorithm A of the BROAD paper) as a broadbench C plugin, float32.
 *
 * The update is x-io's MadgwickAHRSupdate / MadgwickAHRSupdateIMU line by line, with what the
 * published runs did (and the built-in `madgwick --variant xio` does): an exact 1/sqrtf instead
 * of the fast inverse square root, the magnetic reference _2bx, _2bz at half its intended value
 * (x-io's "missing ×2"), the state started from the published first-sample orientation (q0,
 * sensor-to-ENU, turned into x-io's north-west-up frame) and the output turned back to ENU.
 * Compiled without FMA contraction (broadbench's default flags), it reproduces the built-in
 * filter bit for bit.
 *
 *   broadbench search examples/plugins/madgwick_xio.c        # the paper's 30-β grid
 */
#define BROADBENCH_REAL float
#include "broadbench_plugin.h"

#include <math.h>

typedef struct {
    float q0, q1, q2, q3; /* sensor-to-NWU */
    float beta;
    float sampleFreq;
} madgwick_t;

static const double beta_grid[30] = {0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10,
                                     0.11, 0.12, 0.13, 0.14, 0.15, 0.16, 0.17, 0.18, 0.19, 0.20,
                                     0.21, 0.22, 0.23, 0.24, 0.25, 0.26, 0.27, 0.28, 0.29, 0.30};
static const bb_param params[] = {
    {"beta", 0.1, 0.0, 100.0, "rad/s", "gradient step gain (x-io default 0.1)", 0, 30, beta_grid},
};
BROADBENCH_PLUGIN_INFO(params, sizeof(madgwick_t), 9, "x-io MadgwickAHRS in C (float32, as published)")

/* The quarter turn about up between x-io's NWU frame and ENU, and the Hamilton product, in double
 * as broadbench's own conversion computes them. */
static const double H = 0.7071067811865476;

static void mul(const double a[4], const double b[4], double out[4]) {
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

int broadbench_init(void *state, const double *p, double rate, const double q0[4], const double gyr[3],
                    const double acc[3], const double mag[3]) {
    madgwick_t *s = (madgwick_t *)state;
    const double enu_to_nwu[4] = {H, -0.0, -0.0, -H};
    double q[4];
    (void)gyr, (void)acc, (void)mag;
    mul(enu_to_nwu, q0, q);
    s->q0 = (float)q[0], s->q1 = (float)q[1], s->q2 = (float)q[2], s->q3 = (float)q[3];
    s->beta = (float)p[0];
    s->sampleFreq = (float)rate;
    return 0;
}

static float invSqrt(float x) { return 1.0f / sqrtf(x); }

static void updateIMU(madgwick_t *s, float gx, float gy, float gz, float ax, float ay, float az) {
    float q0 = s->q0, q1 = s->q1, q2 = s->q2, q3 = s->q3, beta = s->beta;
    float recipNorm;
    float s0, s1, s2, s3;
    float qDot1, qDot2, qDot3, qDot4;
    float _2q0, _2q1, _2q2, _2q3, _4q0, _4q1, _4q2, _8q1, _8q2, q0q0, q1q1, q2q2, q3q3;

    qDot1 = 0.5f * (-q1 * gx - q2 * gy - q3 * gz);
    qDot2 = 0.5f * (q0 * gx + q2 * gz - q3 * gy);
    qDot3 = 0.5f * (q0 * gy - q1 * gz + q3 * gx);
    qDot4 = 0.5f * (q0 * gz + q1 * gy - q2 * gx);

    if (!((ax == 0.0f) && (ay == 0.0f) && (az == 0.0f))) {
        recipNorm = invSqrt(ax * ax + ay * ay + az * az);
        ax *= recipNorm;
        ay *= recipNorm;
        az *= recipNorm;

        _2q0 = 2.0f * q0;
        _2q1 = 2.0f * q1;
        _2q2 = 2.0f * q2;
        _2q3 = 2.0f * q3;
        _4q0 = 4.0f * q0;
        _4q1 = 4.0f * q1;
        _4q2 = 4.0f * q2;
        _8q1 = 8.0f * q1;
        _8q2 = 8.0f * q2;
        q0q0 = q0 * q0;
        q1q1 = q1 * q1;
        q2q2 = q2 * q2;
        q3q3 = q3 * q3;

        s0 = _4q0 * q2q2 + _2q2 * ax + _4q0 * q1q1 - _2q1 * ay;
        s1 = _4q1 * q3q3 - _2q3 * ax + 4.0f * q0q0 * q1 - _2q0 * ay - _4q1 + _8q1 * q1q1 + _8q1 * q2q2 + _4q1 * az;
        s2 = 4.0f * q0q0 * q2 + _2q0 * ax + _4q2 * q3q3 - _2q3 * ay - _4q2 + _8q2 * q1q1 + _8q2 * q2q2 + _4q2 * az;
        s3 = 4.0f * q1q1 * q3 - _2q1 * ax + 4.0f * q2q2 * q3 - _2q2 * ay;
        recipNorm = invSqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3);
        s0 *= recipNorm;
        s1 *= recipNorm;
        s2 *= recipNorm;
        s3 *= recipNorm;

        qDot1 -= beta * s0;
        qDot2 -= beta * s1;
        qDot3 -= beta * s2;
        qDot4 -= beta * s3;
    }

    q0 += qDot1 * (1.0f / s->sampleFreq);
    q1 += qDot2 * (1.0f / s->sampleFreq);
    q2 += qDot3 * (1.0f / s->sampleFreq);
    q3 += qDot4 * (1.0f / s->sampleFreq);

    recipNorm = invSqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    s->q0 = q0 * recipNorm;
    s->q1 = q1 * recipNorm;
    s->q2 = q2 * recipNorm;
    s->q3 = q3 * recipNorm;
}

static void update(madgwick_t *s, float gx, float gy, float gz, float ax, float ay, float az, float mx, float my,
                   float mz) {
    float q0 = s->q0, q1 = s->q1, q2 = s->q2, q3 = s->q3, beta = s->beta;
    float recipNorm;
    float s0, s1, s2, s3;
    float qDot1, qDot2, qDot3, qDot4;
    float hx, hy;
    float _2q0mx, _2q0my, _2q0mz, _2q1mx, _2bx, _2bz, _4bx, _4bz, _2q0, _2q1, _2q2, _2q3, _2q0q2, _2q2q3, q0q0, q0q1,
        q0q2, q0q3, q1q1, q1q2, q1q3, q2q2, q2q3, q3q3;

    if ((mx == 0.0f) && (my == 0.0f) && (mz == 0.0f)) {
        updateIMU(s, gx, gy, gz, ax, ay, az);
        return;
    }

    qDot1 = 0.5f * (-q1 * gx - q2 * gy - q3 * gz);
    qDot2 = 0.5f * (q0 * gx + q2 * gz - q3 * gy);
    qDot3 = 0.5f * (q0 * gy - q1 * gz + q3 * gx);
    qDot4 = 0.5f * (q0 * gz + q1 * gy - q2 * gx);

    if (!((ax == 0.0f) && (ay == 0.0f) && (az == 0.0f))) {
        recipNorm = invSqrt(ax * ax + ay * ay + az * az);
        ax *= recipNorm;
        ay *= recipNorm;
        az *= recipNorm;

        recipNorm = invSqrt(mx * mx + my * my + mz * mz);
        mx *= recipNorm;
        my *= recipNorm;
        mz *= recipNorm;

        _2q0mx = 2.0f * q0 * mx;
        _2q0my = 2.0f * q0 * my;
        _2q0mz = 2.0f * q0 * mz;
        _2q1mx = 2.0f * q1 * mx;
        _2q0 = 2.0f * q0;
        _2q1 = 2.0f * q1;
        _2q2 = 2.0f * q2;
        _2q3 = 2.0f * q3;
        _2q0q2 = 2.0f * q0 * q2;
        _2q2q3 = 2.0f * q2 * q3;
        q0q0 = q0 * q0;
        q0q1 = q0 * q1;
        q0q2 = q0 * q2;
        q0q3 = q0 * q3;
        q1q1 = q1 * q1;
        q1q2 = q1 * q2;
        q1q3 = q1 * q3;
        q2q2 = q2 * q2;
        q2q3 = q2 * q3;
        q3q3 = q3 * q3;

        /* Reference direction of Earth's magnetic field (x-io: _2bx, _2bz hold bx, bz) */
        hx = mx * q0q0 - _2q0my * q3 + _2q0mz * q2 + mx * q1q1 + _2q1 * my * q2 + _2q1 * mz * q3 - mx * q2q2 - mx * q3q3;
        hy = _2q0mx * q3 + my * q0q0 - _2q0mz * q1 + _2q1mx * q2 - my * q1q1 + my * q2q2 + _2q2 * mz * q3 - my * q3q3;
        _2bx = sqrtf(hx * hx + hy * hy);
        _2bz = -_2q0mx * q2 + _2q0my * q1 + mz * q0q0 + _2q1mx * q3 - mz * q1q1 + _2q2 * my * q3 - mz * q2q2 + mz * q3q3;
        _4bx = 2.0f * _2bx;
        _4bz = 2.0f * _2bz;

        s0 = -_2q2 * (2.0f * q1q3 - _2q0q2 - ax) + _2q1 * (2.0f * q0q1 + _2q2q3 - ay) -
             _2bz * q2 * (_2bx * (0.5f - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx) +
             (-_2bx * q3 + _2bz * q1) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my) +
             _2bx * q2 * (_2bx * (q0q2 + q1q3) + _2bz * (0.5f - q1q1 - q2q2) - mz);
        s1 = _2q3 * (2.0f * q1q3 - _2q0q2 - ax) + _2q0 * (2.0f * q0q1 + _2q2q3 - ay) -
             4.0f * q1 * (1 - 2.0f * q1q1 - 2.0f * q2q2 - az) +
             _2bz * q3 * (_2bx * (0.5f - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx) +
             (_2bx * q2 + _2bz * q0) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my) +
             (_2bx * q3 - _4bz * q1) * (_2bx * (q0q2 + q1q3) + _2bz * (0.5f - q1q1 - q2q2) - mz);
        s2 = -_2q0 * (2.0f * q1q3 - _2q0q2 - ax) + _2q3 * (2.0f * q0q1 + _2q2q3 - ay) -
             4.0f * q2 * (1 - 2.0f * q1q1 - 2.0f * q2q2 - az) +
             (-_4bx * q2 - _2bz * q0) * (_2bx * (0.5f - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx) +
             (_2bx * q1 + _2bz * q3) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my) +
             (_2bx * q0 - _4bz * q2) * (_2bx * (q0q2 + q1q3) + _2bz * (0.5f - q1q1 - q2q2) - mz);
        s3 = _2q1 * (2.0f * q1q3 - _2q0q2 - ax) + _2q2 * (2.0f * q0q1 + _2q2q3 - ay) +
             (-_4bx * q3 + _2bz * q1) * (_2bx * (0.5f - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx) +
             (-_2bx * q0 + _2bz * q2) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my) +
             _2bx * q1 * (_2bx * (q0q2 + q1q3) + _2bz * (0.5f - q1q1 - q2q2) - mz);
        recipNorm = invSqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3);
        s0 *= recipNorm;
        s1 *= recipNorm;
        s2 *= recipNorm;
        s3 *= recipNorm;

        qDot1 -= beta * s0;
        qDot2 -= beta * s1;
        qDot3 -= beta * s2;
        qDot4 -= beta * s3;
    }

    q0 += qDot1 * (1.0f / s->sampleFreq);
    q1 += qDot2 * (1.0f / s->sampleFreq);
    q2 += qDot3 * (1.0f / s->sampleFreq);
    q3 += qDot4 * (1.0f / s->sampleFreq);

    recipNorm = invSqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    s->q0 = q0 * recipNorm;
    s->q1 = q1 * recipNorm;
    s->q2 = q2 * recipNorm;
    s->q3 = q3 * recipNorm;
}

void broadbench_step(void *state, const float gyr[3], const float acc[3], const float mag[3], double q_out[4]) {
    madgwick_t *s = (madgwick_t *)state;
    const double nwu_to_enu[4] = {H, 0.0, 0.0, H};
    update(s, gyr[0], gyr[1], gyr[2], acc[0], acc[1], acc[2], mag[0], mag[1], mag[2]);
    const double q[4] = {s->q0, s->q1, s->q2, s->q3};
    mul(nwu_to_enu, q, q_out);
}
