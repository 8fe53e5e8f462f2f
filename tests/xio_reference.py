"""x-io's MadgwickAHRS.c / MahonyAHRS.c transcribed to Python, operation by operation, as an
independent oracle for the Rust filters (run it with ``np.float32`` for the published
single-precision arithmetic; every intermediate stays in that type). Slow: test slices only."""

from __future__ import annotations

import numpy as np


def madgwick_xio(gyr, acc, mag, rate, beta, q0_nwu, dtype=np.float32, mag_factor=1.0):
    f = dtype
    q0, q1, q2, q3 = (f(v) for v in q0_nwu)
    beta, inv_fs, k = f(beta), f(1.0) / f(rate), f(mag_factor)
    out = np.empty((len(gyr), 4))
    for n in range(len(gyr)):
        gx, gy, gz = (f(v) for v in gyr[n])
        ax, ay, az = (f(v) for v in acc[n])
        mx, my, mz = (f(v) for v in mag[n])
        qd1 = f(0.5) * (-q1 * gx - q2 * gy - q3 * gz)
        qd2 = f(0.5) * (q0 * gx + q2 * gz - q3 * gy)
        qd3 = f(0.5) * (q0 * gy - q1 * gz + q3 * gx)
        qd4 = f(0.5) * (q0 * gz + q1 * gy - q2 * gx)
        if not (ax == 0 and ay == 0 and az == 0):
            r = f(1.0) / np.sqrt(ax * ax + ay * ay + az * az)
            ax, ay, az = ax * r, ay * r, az * r
            if mx == 0 and my == 0 and mz == 0:
                _2q0, _2q1, _2q2, _2q3 = f(2) * q0, f(2) * q1, f(2) * q2, f(2) * q3
                _4q0, _4q1, _4q2 = f(4) * q0, f(4) * q1, f(4) * q2
                _8q1, _8q2 = f(8) * q1, f(8) * q2
                q0q0, q1q1, q2q2, q3q3 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
                s0 = _4q0 * q2q2 + _2q2 * ax + _4q0 * q1q1 - _2q1 * ay
                s1 = (
                    _4q1 * q3q3
                    - _2q3 * ax
                    + f(4) * q0q0 * q1
                    - _2q0 * ay
                    - _4q1
                    + _8q1 * q1q1
                    + _8q1 * q2q2
                    + _4q1 * az
                )
                s2 = (
                    f(4) * q0q0 * q2
                    + _2q0 * ax
                    + _4q2 * q3q3
                    - _2q3 * ay
                    - _4q2
                    + _8q2 * q1q1
                    + _8q2 * q2q2
                    + _4q2 * az
                )
                s3 = f(4) * q1q1 * q3 - _2q1 * ax + f(4) * q2q2 * q3 - _2q2 * ay
            else:
                r = f(1.0) / np.sqrt(mx * mx + my * my + mz * mz)
                mx, my, mz = mx * r, my * r, mz * r
                _2q0mx, _2q0my, _2q0mz, _2q1mx = f(2) * q0 * mx, f(2) * q0 * my, f(2) * q0 * mz, f(2) * q1 * mx
                _2q0, _2q1, _2q2, _2q3 = f(2) * q0, f(2) * q1, f(2) * q2, f(2) * q3
                _2q0q2, _2q2q3 = f(2) * q0 * q2, f(2) * q2 * q3
                q0q0, q0q1, q0q2, q0q3 = q0 * q0, q0 * q1, q0 * q2, q0 * q3
                q1q1, q1q2, q1q3 = q1 * q1, q1 * q2, q1 * q3
                q2q2, q2q3, q3q3 = q2 * q2, q2 * q3, q3 * q3
                hx = (
                    mx * q0q0
                    - _2q0my * q3
                    + _2q0mz * q2
                    + mx * q1q1
                    + _2q1 * my * q2
                    + _2q1 * mz * q3
                    - mx * q2q2
                    - mx * q3q3
                )
                hy = (
                    _2q0mx * q3
                    + my * q0q0
                    - _2q0mz * q1
                    + _2q1mx * q2
                    - my * q1q1
                    + my * q2q2
                    + _2q2 * mz * q3
                    - my * q3q3
                )
                _2bx = k * np.sqrt(hx * hx + hy * hy)
                _2bz = k * (
                    -_2q0mx * q2
                    + _2q0my * q1
                    + mz * q0q0
                    + _2q1mx * q3
                    - mz * q1q1
                    + _2q2 * my * q3
                    - mz * q2q2
                    + mz * q3q3
                )
                _4bx, _4bz = f(2) * _2bx, f(2) * _2bz
                s0 = (
                    -_2q2 * (f(2) * q1q3 - _2q0q2 - ax)
                    + _2q1 * (f(2) * q0q1 + _2q2q3 - ay)
                    - _2bz * q2 * (_2bx * (f(0.5) - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx)
                    + (-_2bx * q3 + _2bz * q1) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my)
                    + _2bx * q2 * (_2bx * (q0q2 + q1q3) + _2bz * (f(0.5) - q1q1 - q2q2) - mz)
                )
                s1 = (
                    _2q3 * (f(2) * q1q3 - _2q0q2 - ax)
                    + _2q0 * (f(2) * q0q1 + _2q2q3 - ay)
                    - f(4) * q1 * (f(1) - f(2) * q1q1 - f(2) * q2q2 - az)
                    + _2bz * q3 * (_2bx * (f(0.5) - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx)
                    + (_2bx * q2 + _2bz * q0) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my)
                    + (_2bx * q3 - _4bz * q1) * (_2bx * (q0q2 + q1q3) + _2bz * (f(0.5) - q1q1 - q2q2) - mz)
                )
                s2 = (
                    -_2q0 * (f(2) * q1q3 - _2q0q2 - ax)
                    + _2q3 * (f(2) * q0q1 + _2q2q3 - ay)
                    - f(4) * q2 * (f(1) - f(2) * q1q1 - f(2) * q2q2 - az)
                    + (-_4bx * q2 - _2bz * q0) * (_2bx * (f(0.5) - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx)
                    + (_2bx * q1 + _2bz * q3) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my)
                    + (_2bx * q0 - _4bz * q2) * (_2bx * (q0q2 + q1q3) + _2bz * (f(0.5) - q1q1 - q2q2) - mz)
                )
                s3 = (
                    _2q1 * (f(2) * q1q3 - _2q0q2 - ax)
                    + _2q2 * (f(2) * q0q1 + _2q2q3 - ay)
                    + (-_4bx * q3 + _2bz * q1) * (_2bx * (f(0.5) - q2q2 - q3q3) + _2bz * (q1q3 - q0q2) - mx)
                    + (-_2bx * q0 + _2bz * q2) * (_2bx * (q1q2 - q0q3) + _2bz * (q0q1 + q2q3) - my)
                    + _2bx * q1 * (_2bx * (q0q2 + q1q3) + _2bz * (f(0.5) - q1q1 - q2q2) - mz)
                )
            r = f(1.0) / np.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
            s0, s1, s2, s3 = s0 * r, s1 * r, s2 * r, s3 * r
            qd1, qd2, qd3, qd4 = qd1 - beta * s0, qd2 - beta * s1, qd3 - beta * s2, qd4 - beta * s3
        q0, q1, q2, q3 = q0 + qd1 * inv_fs, q1 + qd2 * inv_fs, q2 + qd3 * inv_fs, q3 + qd4 * inv_fs
        r = f(1.0) / np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 * r, q1 * r, q2 * r, q3 * r
        out[n] = (q0, q1, q2, q3)
    return out


def mahony_xio(gyr, acc, mag, rate, kp, ki, q0_nwu, dtype=np.float32):
    f = dtype
    q0, q1, q2, q3 = (f(v) for v in q0_nwu)
    two_kp, two_ki, inv_fs = f(2.0 * kp), f(2.0 * ki), f(1.0) / f(rate)
    ifx = ify = ifz = f(0.0)
    out = np.empty((len(gyr), 4))
    for n in range(len(gyr)):
        gx, gy, gz = (f(v) for v in gyr[n])
        ax, ay, az = (f(v) for v in acc[n])
        mx, my, mz = (f(v) for v in mag[n])
        if not (ax == 0 and ay == 0 and az == 0):
            r = f(1.0) / np.sqrt(ax * ax + ay * ay + az * az)
            ax, ay, az = ax * r, ay * r, az * r
            if mx == 0 and my == 0 and mz == 0:
                hvx, hvy, hvz = q1 * q3 - q0 * q2, q0 * q1 + q2 * q3, q0 * q0 - f(0.5) + q3 * q3
                hex_, hey, hez = ay * hvz - az * hvy, az * hvx - ax * hvz, ax * hvy - ay * hvx
            else:
                r = f(1.0) / np.sqrt(mx * mx + my * my + mz * mz)
                mx, my, mz = mx * r, my * r, mz * r
                q0q0, q0q1, q0q2, q0q3 = q0 * q0, q0 * q1, q0 * q2, q0 * q3
                q1q1, q1q2, q1q3 = q1 * q1, q1 * q2, q1 * q3
                q2q2, q2q3, q3q3 = q2 * q2, q2 * q3, q3 * q3
                hx = f(2) * (mx * (f(0.5) - q2q2 - q3q3) + my * (q1q2 - q0q3) + mz * (q1q3 + q0q2))
                hy = f(2) * (mx * (q1q2 + q0q3) + my * (f(0.5) - q1q1 - q3q3) + mz * (q2q3 - q0q1))
                bx = np.sqrt(hx * hx + hy * hy)
                bz = f(2) * (mx * (q1q3 - q0q2) + my * (q2q3 + q0q1) + mz * (f(0.5) - q1q1 - q2q2))
                hvx, hvy, hvz = q1q3 - q0q2, q0q1 + q2q3, q0q0 - f(0.5) + q3q3
                hwx = bx * (f(0.5) - q2q2 - q3q3) + bz * (q1q3 - q0q2)
                hwy = bx * (q1q2 - q0q3) + bz * (q0q1 + q2q3)
                hwz = bx * (q0q2 + q1q3) + bz * (f(0.5) - q1q1 - q2q2)
                hex_ = (ay * hvz - az * hvy) + (my * hwz - mz * hwy)
                hey = (az * hvx - ax * hvz) + (mz * hwx - mx * hwz)
                hez = (ax * hvy - ay * hvx) + (mx * hwy - my * hwx)
            if two_ki > 0:
                ifx, ify, ifz = ifx + two_ki * hex_ * inv_fs, ify + two_ki * hey * inv_fs, ifz + two_ki * hez * inv_fs
                gx, gy, gz = gx + ifx, gy + ify, gz + ifz
            else:
                ifx = ify = ifz = f(0.0)
            gx, gy, gz = gx + two_kp * hex_, gy + two_kp * hey, gz + two_kp * hez
        h = f(0.5) * inv_fs
        gx, gy, gz = gx * h, gy * h, gz * h
        qa, qb, qc = q0, q1, q2
        q0 = q0 + (-qb * gx - qc * gy - q3 * gz)
        q1 = q1 + (qa * gx + qc * gz - q3 * gy)
        q2 = q2 + (qa * gy - qb * gz + q3 * gx)
        q3 = q3 + (qa * gz + qb * gy - qc * gx)
        r = f(1.0) / np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 * r, q1 * r, q2 * r, q3 * r
        out[n] = (q0, q1, q2, q3)
    return out
