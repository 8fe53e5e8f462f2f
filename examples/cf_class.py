import numpy as np

from broadbench.algorithms import Param, algorithm


@algorithm(params=[Param("gain", 1.0, "rad/s", (0.0, 20.0), "linear", doc="correction gain")])
class Complementary:
    """Integrates the gyroscope, pulled towards the accelerometer's up and the magnetometer's east."""

    def __init__(self, rate, q0, *, gain):
        self.dt, self.gain, self.q = 1.0 / rate, gain, np.array(q0)

    def update(self, gyr, acc, mag):
        w, x, y, z = self.q
        up = acc / np.linalg.norm(acc)
        east = np.cross(mag, up)
        east /= np.linalg.norm(east)
        # The same two axes as the estimate sees them (rows of its rotation matrix)
        up_q = np.array([2 * (x * z - w * y), 2 * (w * x + y * z), w * w - x * x - y * y + z * z])
        east_q = np.array([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)])
        ox, oy, oz = gyr + self.gain * (np.cross(up, up_q) + np.cross(east, east_q))
        dq = np.array(
            [-x * ox - y * oy - z * oz, w * ox + y * oz - z * oy, w * oy - x * oz + z * ox, w * oz + x * oy - y * ox]
        )
        self.q = self.q + 0.5 * self.dt * dq
        self.q /= np.linalg.norm(self.q)
        return self.q
