"""x-io's Mahony and Madgwick as numba plugins, transcribed from crates/core/src/filters/{mahony,madgwick}.rs
operation by operation (float64), to be compared with the built-in ``mahony --variant f64`` and
``madgwick --variant fixed64``; plus plugins that fail on purpose.

State in x-io's NWU frame (``frame="nwu"``): the built-ins rotate their output into ENU the same way.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from broadbench.algorithms import Param, numba_filter
from broadbench.algorithms.complementary import MADGWICK_PARAMS, MAHONY_PARAMS


@numba.njit(nogil=True, error_model="numpy")
def _unit(v0, v1, v2):
    r = 1.0 / math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    return v0 * r, v1 * r, v2 * r


@numba_filter("numba-mahony", params=MAHONY_PARAMS, state_size=7, frame="nwu")
class Mahony:
    """x-io MahonyAHRS in float64 (numba plugin)."""

    def init(state, params, rate, q0, gyr, acc, mag):
        for i in range(4):
            state[i] = q0[i]
        # state[4:7], the integral, starts at zero (the driver zeroes the state)

    def step(state, params, dt, gyr, acc, mag):
        two_kp, two_ki = 2.0 * params[0], 2.0 * params[1]
        q0, q1, q2, q3 = state[0], state[1], state[2], state[3]
        gx, gy, gz = gyr[0], gyr[1], gyr[2]
        ax, ay, az = acc[0], acc[1], acc[2]
        mx, my, mz = mag[0], mag[1], mag[2]
        if not (ax == 0.0 and ay == 0.0 and az == 0.0):
            ax, ay, az = _unit(ax, ay, az)
            if mx == 0.0 and my == 0.0 and mz == 0.0:
                halfvx = q1 * q3 - q0 * q2
                halfvy = q0 * q1 + q2 * q3
                halfvz = q0 * q0 - 0.5 + q3 * q3
                ex = ay * halfvz - az * halfvy
                ey = az * halfvx - ax * halfvz
                ez = ax * halfvy - ay * halfvx
            else:
                mx, my, mz = _unit(mx, my, mz)
                q0q0, q0q1, q0q2, q0q3 = q0 * q0, q0 * q1, q0 * q2, q0 * q3
                q1q1, q1q2, q1q3 = q1 * q1, q1 * q2, q1 * q3
                q2q2, q2q3, q3q3 = q2 * q2, q2 * q3, q3 * q3
                hx = 2.0 * (mx * (0.5 - q2q2 - q3q3) + my * (q1q2 - q0q3) + mz * (q1q3 + q0q2))
                hy = 2.0 * (mx * (q1q2 + q0q3) + my * (0.5 - q1q1 - q3q3) + mz * (q2q3 - q0q1))
                bx = math.sqrt(hx * hx + hy * hy)
                bz = 2.0 * (mx * (q1q3 - q0q2) + my * (q2q3 + q0q1) + mz * (0.5 - q1q1 - q2q2))
                halfvx = q1q3 - q0q2
                halfvy = q0q1 + q2q3
                halfvz = q0q0 - 0.5 + q3q3
                halfwx = bx * (0.5 - q2q2 - q3q3) + bz * (q1q3 - q0q2)
                halfwy = bx * (q1q2 - q0q3) + bz * (q0q1 + q2q3)
                halfwz = bx * (q0q2 + q1q3) + bz * (0.5 - q1q1 - q2q2)
                ex = (ay * halfvz - az * halfvy) + (my * halfwz - mz * halfwy)
                ey = (az * halfvx - ax * halfvz) + (mz * halfwx - mx * halfwz)
                ez = (ax * halfvy - ay * halfvx) + (mx * halfwy - my * halfwx)
            if two_ki > 0.0:
                state[4] = state[4] + two_ki * ex * dt
                state[5] = state[5] + two_ki * ey * dt
                state[6] = state[6] + two_ki * ez * dt
                gx, gy, gz = gx + state[4], gy + state[5], gz + state[6]
            else:
                state[4] = state[5] = state[6] = 0.0
            gx, gy, gz = gx + two_kp * ex, gy + two_kp * ey, gz + two_kp * ez
        h = 0.5 * dt
        gx, gy, gz = gx * h, gy * h, gz * h
        n0 = q0 + (-q1 * gx - q2 * gy - q3 * gz)
        n1 = q1 + (q0 * gx + q2 * gz - q3 * gy)
        n2 = q2 + (q0 * gy - q1 * gz + q3 * gx)
        n3 = q3 + (q0 * gz + q1 * gy - q2 * gx)
        r = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
        state[0], state[1], state[2], state[3] = n0 * r, n1 * r, n2 * r, n3 * r


@numba_filter("numba-madgwick", params=MADGWICK_PARAMS, state_size=4, frame="nwu")
class Madgwick:
    """x-io MadgwickAHRS with the intended magnetic reference, float64 (numba plugin)."""

    def init(state, params, rate, q0, gyr, acc, mag):
        for i in range(4):
            state[i] = q0[i]

    def step(state, params, dt, gyr, acc, mag):
        beta = params[0]
        q0, q1, q2, q3 = state[0], state[1], state[2], state[3]
        gx, gy, gz = gyr[0], gyr[1], gyr[2]
        ax, ay, az = acc[0], acc[1], acc[2]
        mx, my, mz = mag[0], mag[1], mag[2]
        qdot1 = 0.5 * (-q1 * gx - q2 * gy - q3 * gz)
        qdot2 = 0.5 * (q0 * gx + q2 * gz - q3 * gy)
        qdot3 = 0.5 * (q0 * gy - q1 * gz + q3 * gx)
        qdot4 = 0.5 * (q0 * gz + q1 * gy - q2 * gx)
        if not (ax == 0.0 and ay == 0.0 and az == 0.0):
            ax, ay, az = _unit(ax, ay, az)
            if mx == 0.0 and my == 0.0 and mz == 0.0:
                _2q0, _2q1, _2q2, _2q3 = 2.0 * q0, 2.0 * q1, 2.0 * q2, 2.0 * q3
                _4q0, _4q1, _4q2 = 4.0 * q0, 4.0 * q1, 4.0 * q2
                _8q1, _8q2 = 8.0 * q1, 8.0 * q2
                q0q0, q1q1, q2q2, q3q3 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
                s0 = _4q0 * q2q2 + _2q2 * ax + _4q0 * q1q1 - _2q1 * ay
                s1 = (
                    _4q1 * q3q3 - _2q3 * ax + 4.0 * q0q0 * q1 - _2q0 * ay - _4q1 + _8q1 * q1q1 + _8q1 * q2q2 + _4q1 * az
                )
                s2 = (
                    4.0 * q0q0 * q2 + _2q0 * ax + _4q2 * q3q3 - _2q3 * ay - _4q2 + _8q2 * q1q1 + _8q2 * q2q2 + _4q2 * az
                )
                s3 = 4.0 * q1q1 * q3 - _2q1 * ax + 4.0 * q2q2 * q3 - _2q2 * ay
            else:
                mx, my, mz = _unit(mx, my, mz)
                _2q0mx, _2q0my, _2q0mz, _2q1mx = 2.0 * q0 * mx, 2.0 * q0 * my, 2.0 * q0 * mz, 2.0 * q1 * mx
                _2q0, _2q1, _2q2, _2q3 = 2.0 * q0, 2.0 * q1, 2.0 * q2, 2.0 * q3
                _2q0q2, _2q2q3 = 2.0 * q0 * q2, 2.0 * q2 * q3
                q0q0, q0q1, q0q2, q0q3 = q0 * q0, q0 * q1, q0 * q2, q0 * q3
                q1q1, q1q2, q1q3 = q1 * q1, q1 * q2, q1 * q3
                q2q2, q2q3, q3q3 = q2 * q2, q2 * q3, q3 * q3
                hx = mx * q0q0 - _2q0my * q3 + _2q0mz * q2 + mx * q1q1 + _2q1 * my * q2 + _2q1 * mz * q3
                hx = hx - mx * q2q2 - mx * q3q3
                hy = _2q0mx * q3 + my * q0q0 - _2q0mz * q1 + _2q1mx * q2 - my * q1q1 + my * q2q2 + _2q2 * mz * q3
                hy = hy - my * q3q3
                _2bx = 2.0 * math.sqrt(hx * hx + hy * hy)
                _2bz = 2.0 * (
                    -_2q0mx * q2
                    + _2q0my * q1
                    + mz * q0q0
                    + _2q1mx * q3
                    - mz * q1q1
                    + _2q2 * my * q3
                    - mz * q2q2
                    + mz * q3q3
                )
                _4bx, _4bz = 2.0 * _2bx, 2.0 * _2bz
                fgx = 2.0 * q1q3 - _2q0q2 - ax
                fgy = 2.0 * q0q1 + _2q2q3 - ay
                fgz = 1.0 - 2.0 * q1q1 - 2.0 * q2q2 - az
                fmx = _2bx * (0.5 - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx
                fmy = _2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my
                fmz = _2bx * (q0q2 + q1q3) + _2bz * (0.5 - q1q1 - q2q2) - mz
                s0 = -_2q2 * fgx + _2q1 * fgy - _2bz * q2 * fmx + (-_2bx * q3 + _2bz * q1) * fmy + _2bx * q2 * fmz
                s1 = _2q3 * fgx + _2q0 * fgy - 4.0 * q1 * fgz + _2bz * q3 * fmx + (_2bx * q2 + _2bz * q0) * fmy
                s1 = s1 + (_2bx * q3 - _4bz * q1) * fmz
                s2 = -_2q0 * fgx + _2q3 * fgy - 4.0 * q2 * fgz + (-_4bx * q2 - _2bz * q0) * fmx
                s2 = s2 + (_2bx * q1 + _2bz * q3) * fmy + (_2bx * q0 - _4bz * q2) * fmz
                s3 = _2q1 * fgx + _2q2 * fgy + (-_4bx * q3 + _2bz * q1) * fmx + (-_2bx * q0 + _2bz * q2) * fmy
                s3 = s3 + _2bx * q1 * fmz
            r = 1.0 / math.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
            qdot1 = qdot1 - beta * (s0 * r)
            qdot2 = qdot2 - beta * (s1 * r)
            qdot3 = qdot3 - beta * (s2 * r)
            qdot4 = qdot4 - beta * (s3 * r)
        q0, q1, q2, q3 = q0 + qdot1 * dt, q1 + qdot2 * dt, q2 + qdot3 * dt, q3 + qdot4 * dt
        r = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        state[0], state[1], state[2], state[3] = q0 * r, q1 * r, q2 * r, q3 * r


@numba_filter("numba-faulty", params=[Param("beta", 0.1, "rad/s", (0.0, 10.0))], state_size=4)
class Faulty:
    """Holds its start; NaN after sample 100 for beta >= 5, raises for beta >= 8."""

    def init(state, params, rate, q0, gyr, acc, mag):
        for i in range(4):
            state[i] = q0[i]

    def step(state, params, dt, gyr, acc, mag):
        if params[0] >= 8.0:
            raise ValueError("beta >= 8 refused")
        if params[0] >= 5.0 and state[3] > -2.0:
            state[0] = math.nan


@numba_filter(
    "numba-breaks",
    params=[Param("at", 0.0, "sample", (0.0, 1e9)), Param("scale", 1.0, "", (-1.0, 2.0))],
    state_size=5,
)
class Breaks:
    """Holds its start; after sample ``at`` its quaternion is scaled by ``scale``, NaN for a negative one."""

    def init(state, params, rate, q0, gyr, acc, mag):
        for i in range(4):
            state[i] = q0[i]
        # state[4] counts the samples (zeroed by the driver)

    def step(state, params, dt, gyr, acc, mag):
        if state[4] == params[0]:
            for i in range(4):
                state[i] = state[i] * params[1] if params[1] >= 0.0 else math.nan
        state[4] += 1.0


@numba_filter(
    "numba-breaks32",
    params=[Param("at", 0.0, "sample", (0.0, 1e9)), Param("scale", 1.0, "", (-1.0, 2.0))],
    state_size=5,
    dtype=np.float32,
)
class Breaks32(Breaks):
    """:class:`Breaks` in float32."""
