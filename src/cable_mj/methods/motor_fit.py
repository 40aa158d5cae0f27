"""A robot's estimate of its own motor from its own readings: what a decentralised controller
needs to tell a fast motor from a slow one (the adaptive bound, :mod:`cable_mj.methods.bound.adaptive`,
and the student's memory, :mod:`cable_mj.methods.memory`, both use it).

The ``proprio`` set reads the motor current as c = (V - K v) / V_max (K the back-EMF constant,
v the reel speed). A robot knows the voltage V its motor got (its own command, ``delay`` periods
before), so every period gives one reading of K v = V - c V_max, and K is their least-squares
fit to its speed readings, K = sum((V - c V_max) v) / sum(v^2 - s_v^2), s_v the speed reading's
noise (which would bias K low).
"""

from __future__ import annotations

import numpy as np

from cable_mj.envs.observations import PROPRIO_NOISE, REEL_SPEED_SCALE

#: Where the proprioceptive inputs sit in a ``proprio`` row: reel speed, motor current.
SPEED, CURRENT = 5, 6
#: Standard deviation of a reel speed reading, m/s (the sensor's stated noise).
SPEED_NOISE = PROPRIO_NOISE[1] * REEL_SPEED_SCALE


class MotorFit:
    """The running least-squares fit of K for a batch of motors (``v_max``: each one's voltage limit)."""

    def __init__(self, v_max: np.ndarray):
        self.v_max = np.asarray(v_max, dtype=float)
        self.moment, self.power = np.zeros(len(self.v_max)), np.zeros(len(self.v_max))

    def start(self, rows) -> None:
        """Forget the readings of ``rows`` (a new episode, maybe a new motor)."""
        self.moment[rows] = self.power[rows] = 0.0

    def add(self, applied: np.ndarray, inputs: np.ndarray, rows=slice(None)) -> None:
        """The readings ``inputs`` (R, 7) of motors ``rows`` after a period at ``applied`` volts (R,)."""
        speed = inputs[:, SPEED] * REEL_SPEED_SCALE
        drive = applied - inputs[:, CURRENT] * self.v_max[rows]  # = K v
        self.moment[rows] += drive * speed
        self.power[rows] += speed * speed - SPEED_NOISE**2

    def emf(self, rows=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """K (R,) of motors ``rows`` and its relative standard error (inf where the readings do not pin it yet)."""
        moment, power = self.moment[rows], self.power[rows]
        with np.errstate(divide="ignore", invalid="ignore"):
            emf = moment / power
            noise = np.hypot(PROPRIO_NOISE[2] * self.v_max[rows], emf * SPEED_NOISE)
            error = noise / (emf * np.sqrt(np.maximum(power, 0.0)))
        good = (power > 0) & (emf > 0) & np.isfinite(error)
        return np.where(power > 0, emf, np.inf), np.where(good, error, np.inf)
