import math

from broadbench.algorithms import Param, numba_filter


@numba_filter(params=[Param("gain", 1.0, "rad/s", (0.0, 20.0), "linear", doc="correction gain")], state_size=4)
class Complementary:
    """The same filter as cf_class.py, compiled with numba."""

    def init(state, params, rate, q0, gyr, acc, mag):
        for i in range(4):
            state[i] = q0[i]

    def step(state, params, dt, gyr, acc, mag):
        w, x, y, z = state[0], state[1], state[2], state[3]
        r = 1.0 / math.sqrt(acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2)
        ux, uy, uz = acc[0] * r, acc[1] * r, acc[2] * r
        ex, ey, ez = mag[1] * uz - mag[2] * uy, mag[2] * ux - mag[0] * uz, mag[0] * uy - mag[1] * ux
        r = 1.0 / math.sqrt(ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex * r, ey * r, ez * r
        # The same two axes as the estimate sees them (rows of its rotation matrix)
        vx, vy, vz = 2 * (x * z - w * y), 2 * (w * x + y * z), w * w - x * x - y * y + z * z
        hx, hy, hz = w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)
        k = params[0]
        ox = gyr[0] + k * ((uy * vz - uz * vy) + (ey * hz - ez * hy))
        oy = gyr[1] + k * ((uz * vx - ux * vz) + (ez * hx - ex * hz))
        oz = gyr[2] + k * ((ux * vy - uy * vx) + (ex * hy - ey * hx))
        h = 0.5 * dt
        w, x, y, z = (
            w + h * (-x * ox - y * oy - z * oz),
            x + h * (w * ox + y * oz - z * oy),
            y + h * (w * oy - x * oz + z * ox),
            z + h * (w * oz + x * oy - y * ox),
        )
        r = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        state[0], state[1], state[2], state[3] = w * r, x * r, y * r, z * r
