/* The same filter as cf_class.py, in C against broadbench's plugin ABI (float64). */
#include "broadbench_plugin.h"

#include <math.h>

typedef struct {
    double w, x, y, z; /* sensor-to-ENU */
    double gain, dt;
} cf_t;

static const bb_param params[] = {{"gain", 1.0, 0.0, 20.0, "rad/s", "correction gain", 0, 0, NULL}};
BROADBENCH_PLUGIN_INFO(params, sizeof(cf_t), 9, "complementary filter towards acc up and mag east (C)")

int broadbench_init(void *state, const double *p, double rate, const double q0[4], const double gyr[3],
                    const double acc[3], const double mag[3]) {
    cf_t *s = (cf_t *)state;
    (void)gyr, (void)acc, (void)mag;
    s->w = q0[0], s->x = q0[1], s->y = q0[2], s->z = q0[3];
    s->gain = p[0];
    s->dt = 1.0 / rate;
    return 0;
}

void broadbench_step(void *state, const double gyr[3], const double acc[3], const double mag[3], double q[4]) {
    cf_t *s = (cf_t *)state;
    double w = s->w, x = s->x, y = s->y, z = s->z, k = s->gain;
    double r = 1.0 / sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]);
    double ux = acc[0] * r, uy = acc[1] * r, uz = acc[2] * r;
    double ex = mag[1] * uz - mag[2] * uy, ey = mag[2] * ux - mag[0] * uz, ez = mag[0] * uy - mag[1] * ux;
    r = 1.0 / sqrt(ex * ex + ey * ey + ez * ez);
    ex *= r, ey *= r, ez *= r;
    /* The same two axes as the estimate sees them (rows of its rotation matrix) */
    double vx = 2 * (x * z - w * y), vy = 2 * (w * x + y * z), vz = w * w - x * x - y * y + z * z;
    double hx = w * w + x * x - y * y - z * z, hy = 2 * (x * y - w * z), hz = 2 * (x * z + w * y);
    double ox = gyr[0] + k * ((uy * vz - uz * vy) + (ey * hz - ez * hy));
    double oy = gyr[1] + k * ((uz * vx - ux * vz) + (ez * hx - ex * hz));
    double oz = gyr[2] + k * ((ux * vy - uy * vx) + (ex * hy - ey * hx));
    double h = 0.5 * s->dt;
    double nw = w + h * (-x * ox - y * oy - z * oz), nx = x + h * (w * ox + y * oz - z * oy),
           ny = y + h * (w * oy - x * oz + z * ox), nz = z + h * (w * oz + x * oy - y * ox);
    r = 1.0 / sqrt(nw * nw + nx * nx + ny * ny + nz * nz);
    s->w = q[0] = nw * r, s->x = q[1] = nx * r, s->y = q[2] = ny * r, s->z = q[3] = nz * r;
}
