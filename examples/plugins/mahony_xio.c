/*
 * x-io's MahonyAHRS.c (Algorithm B of the BROAD paper) as a broadbench C plugin, float32.
 *
 * MahonyAHRSupdate / MahonyAHRSupdateIMU line by line, as the published runs (and the built-in
 * `mahony --variant xio`) ran them: exact 1/sqrtf, twoKp = 2·Kp and twoKi = 2·Ki, the state started
 * from the published first-sample orientation (q0, sensor-to-ENU, turned into x-io's north-west-up
 * frame) and the output turned back to ENU. Bit for bit the built-in filter when compiled without
 * FMA contraction (broadbench's default flags).
 *
 *   broadbench search examples/plugins/mahony_xio.c          # the paper's 100 × 41 grid
 */
#define BROADBENCH_REAL float
#include "broadbench_plugin.h"

#include <math.h>

typedef struct {
    float q0, q1, q2, q3;                        /* sensor-to-NWU */
    float integralFBx, integralFBy, integralFBz; /* integral error terms scaled by Ki */
    float twoKp, twoKi;
    float sampleFreq;
} mahony_t;

static double kp_grid[100], ki_grid[41];
static const bb_param params[] = {
    {"Kp", 0.5, 0.0, 100.0, "rad/s", "proportional gain (x-io default 0.5)", 0, 100, kp_grid},
    {"Ki", 0.0, 0.0, 100.0, "rad/s²", "integral gain of the gyroscope bias estimate, 0 disables it", 0, 41, ki_grid},
};

/* The paper's grids, Kp 0.02…2.00 step 0.02 and Ki 0…0.004 step 0.0001, filled before the info is read
 * (values as Python's round(0.02 * k, 2) gives them: the nearest double to each decimal). */
__attribute__((constructor)) static void fill_grids(void) {
    for (int k = 1; k <= 100; k++) kp_grid[k - 1] = (double)(2 * k) / 100.0;
    for (int k = 0; k <= 40; k++) ki_grid[k] = (double)k / 10000.0;
}

BROADBENCH_PLUGIN_INFO(params, sizeof(mahony_t), 9, "x-io MahonyAHRS in C (float32, as published)")

static const double H = 0.7071067811865476;

static void mul(const double a[4], const double b[4], double out[4]) {
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

int broadbench_init(void *state, const double *p, double rate, const double q0[4], const double gyr[3],
                    const double acc[3], const double mag[3]) {
    mahony_t *s = (mahony_t *)state;
    const double enu_to_nwu[4] = {H, -0.0, -0.0, -H};
    double q[4];
    (void)gyr, (void)acc, (void)mag;
    mul(enu_to_nwu, q0, q);
    s->q0 = (float)q[0], s->q1 = (float)q[1], s->q2 = (float)q[2], s->q3 = (float)q[3];
    s->twoKp = (float)(2.0 * p[0]);
    s->twoKi = (float)(2.0 * p[1]);
    s->sampleFreq = (float)rate;
    return 0;
}

static float invSqrt(float x) { return 1.0f / sqrtf(x); }

static void updateIMU(mahony_t *s, float gx, float gy, float gz, float ax, float ay, float az) {
    float q0 = s->q0, q1 = s->q1, q2 = s->q2, q3 = s->q3;
    float recipNorm;
    float halfvx, halfvy, halfvz;
    float halfex, halfey, halfez;
    float qa, qb, qc;

    if (!((ax == 0.0f) && (ay == 0.0f) && (az == 0.0f))) {
        recipNorm = invSqrt(ax * ax + ay * ay + az * az);
        ax *= recipNorm;
        ay *= recipNorm;
        az *= recipNorm;

        halfvx = q1 * q3 - q0 * q2;
        halfvy = q0 * q1 + q2 * q3;
        halfvz = q0 * q0 - 0.5f + q3 * q3;

        halfex = (ay * halfvz - az * halfvy);
        halfey = (az * halfvx - ax * halfvz);
        halfez = (ax * halfvy - ay * halfvx);

        if (s->twoKi > 0.0f) {
            s->integralFBx += s->twoKi * halfex * (1.0f / s->sampleFreq);
            s->integralFBy += s->twoKi * halfey * (1.0f / s->sampleFreq);
            s->integralFBz += s->twoKi * halfez * (1.0f / s->sampleFreq);
            gx += s->integralFBx;
            gy += s->integralFBy;
            gz += s->integralFBz;
        } else {
            s->integralFBx = 0.0f;
            s->integralFBy = 0.0f;
            s->integralFBz = 0.0f;
        }

        gx += s->twoKp * halfex;
        gy += s->twoKp * halfey;
        gz += s->twoKp * halfez;
    }

    gx *= (0.5f * (1.0f / s->sampleFreq));
    gy *= (0.5f * (1.0f / s->sampleFreq));
    gz *= (0.5f * (1.0f / s->sampleFreq));
    qa = q0;
    qb = q1;
    qc = q2;
    q0 += (-qb * gx - qc * gy - q3 * gz);
    q1 += (qa * gx + qc * gz - q3 * gy);
    q2 += (qa * gy - qb * gz + q3 * gx);
    q3 += (qa * gz + qb * gy - qc * gx);

    recipNorm = invSqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    s->q0 = q0 * recipNorm;
    s->q1 = q1 * recipNorm;
    s->q2 = q2 * recipNorm;
    s->q3 = q3 * recipNorm;
}

static void update(mahony_t *s, float gx, float gy, float gz, float ax, float ay, float az, float mx, float my,
                   float mz) {
    float q0 = s->q0, q1 = s->q1, q2 = s->q2, q3 = s->q3;
    float recipNorm;
    float q0q0, q0q1, q0q2, q0q3, q1q1, q1q2, q1q3, q2q2, q2q3, q3q3;
    float hx, hy, bx, bz;
    float halfvx, halfvy, halfvz, halfwx, halfwy, halfwz;
    float halfex, halfey, halfez;
    float qa, qb, qc;

    if ((mx == 0.0f) && (my == 0.0f) && (mz == 0.0f)) {
        updateIMU(s, gx, gy, gz, ax, ay, az);
        return;
    }

    if (!((ax == 0.0f) && (ay == 0.0f) && (az == 0.0f))) {
        recipNorm = invSqrt(ax * ax + ay * ay + az * az);
        ax *= recipNorm;
        ay *= recipNorm;
        az *= recipNorm;

        recipNorm = invSqrt(mx * mx + my * my + mz * mz);
        mx *= recipNorm;
        my *= recipNorm;
        mz *= recipNorm;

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

        hx = 2.0f * (mx * (0.5f - q2q2 - q3q3) + my * (q1q2 - q0q3) + mz * (q1q3 + q0q2));
        hy = 2.0f * (mx * (q1q2 + q0q3) + my * (0.5f - q1q1 - q3q3) + mz * (q2q3 - q0q1));
        bx = sqrtf(hx * hx + hy * hy);
        bz = 2.0f * (mx * (q1q3 - q0q2) + my * (q2q3 + q0q1) + mz * (0.5f - q1q1 - q2q2));

        halfvx = q1q3 - q0q2;
        halfvy = q0q1 + q2q3;
        halfvz = q0q0 - 0.5f + q3q3;
        halfwx = bx * (0.5f - q2q2 - q3q3) + bz * (q1q3 - q0q2);
        halfwy = bx * (q1q2 - q0q3) + bz * (q0q1 + q2q3);
        halfwz = bx * (q0q2 + q1q3) + bz * (0.5f - q1q1 - q2q2);

        halfex = (ay * halfvz - az * halfvy) + (my * halfwz - mz * halfwy);
        halfey = (az * halfvx - ax * halfvz) + (mz * halfwx - mx * halfwz);
        halfez = (ax * halfvy - ay * halfvx) + (mx * halfwy - my * halfwx);

        if (s->twoKi > 0.0f) {
            s->integralFBx += s->twoKi * halfex * (1.0f / s->sampleFreq);
            s->integralFBy += s->twoKi * halfey * (1.0f / s->sampleFreq);
            s->integralFBz += s->twoKi * halfez * (1.0f / s->sampleFreq);
            gx += s->integralFBx;
            gy += s->integralFBy;
            gz += s->integralFBz;
        } else {
            s->integralFBx = 0.0f;
            s->integralFBy = 0.0f;
            s->integralFBz = 0.0f;
        }

        gx += s->twoKp * halfex;
        gy += s->twoKp * halfey;
        gz += s->twoKp * halfez;
    }

    gx *= (0.5f * (1.0f / s->sampleFreq));
    gy *= (0.5f * (1.0f / s->sampleFreq));
    gz *= (0.5f * (1.0f / s->sampleFreq));
    qa = q0;
    qb = q1;
    qc = q2;
    q0 += (-qb * gx - qc * gy - q3 * gz);
    q1 += (qa * gx + qc * gz - q3 * gy);
    q2 += (qa * gy - qb * gz + q3 * gx);
    q3 += (qa * gz + qb * gy - qc * gx);

    recipNorm = invSqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);
    s->q0 = q0 * recipNorm;
    s->q1 = q1 * recipNorm;
    s->q2 = q2 * recipNorm;
    s->q3 = q3 * recipNorm;
}

void broadbench_step(void *state, const float gyr[3], const float acc[3], const float mag[3], double q_out[4]) {
    mahony_t *s = (mahony_t *)state;
    const double nwu_to_enu[4] = {H, 0.0, 0.0, H};
    update(s, gyr[0], gyr[1], gyr[2], acc[0], acc[1], acc[2], mag[0], mag[1], mag[2]);
    const double q[4] = {s->q0, s->q1, s->q2, s->q3};
    mul(nwu_to_enu, q, q_out);
}
