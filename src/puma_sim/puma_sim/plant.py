"""The kinematic plant of §4.1 (i): joint controllers are fast, so q_dot = q_dot_ds (numpy only)."""

import numpy as np


class KinematicPlant:
    """Euler-integrated joint positions, ``q(k+1) = q(k) + Ts * q_dot_ds(k)``.

    :param q0: initial joint angles, shape (n,), rad
    :param sample_time: Ts, s
    """

    def __init__(self, q0, sample_time):
        q0 = np.array(q0, dtype=float)
        if q0.ndim != 1 or not np.all(np.isfinite(q0)):
            raise ValueError(f'initial joint angles must be a finite vector, got {q0}')
        if not sample_time > 0.0:
            raise ValueError(f'sample time must be > 0 s, got {sample_time}')
        self.sample_time = float(sample_time)
        self.q = q0
        self.q_dot = np.zeros_like(q0)
        self.step_count = 0

    @property
    def time(self):
        """Simulated time of the current sample, s (k * Ts, exact for any k)."""
        return self.step_count * self.sample_time

    def step(self, q_dot):
        """Apply the joint speeds for one sample and return the new joint angles, rad."""
        q_dot = np.asarray(q_dot, dtype=float)
        if q_dot.shape != self.q.shape:
            raise ValueError(f'joint speed command has shape {q_dot.shape}, expected {self.q.shape}')
        self.q = self.q + self.sample_time * q_dot
        self.q_dot = q_dot.copy()
        self.step_count += 1
        return self.q
