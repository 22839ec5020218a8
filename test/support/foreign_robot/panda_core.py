"""A controller of the foreign-robot test's own: Franka Panda (7 joints), redundant resolved rate.

Nothing from this workspace's controller is used: the robot is roboticstoolbox-python's URDF Panda
(its C-accelerated ETS ``fkine``/``jacob0``, ~80 us per sample), the path is a circle, the
controller a damped pseudo-inverse of the 3x7 position Jacobian with proportional feedback, and
the saturation a per-joint clip at limits of this file's own. numpy + roboticstoolbox only.
"""

import numpy as np

import roboticstoolbox as rtb

JOINT_NAMES = [f'panda_joint{i + 1}' for i in range(7)]
#: Joint speed limits, rad/s: a quarter of the Panda's datasheet values (2.175 / 2.61 rad/s).
LIMIT = 0.25 * np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, np.pi / 4.0])  # the toolbox's "qr" pose
RADIUS = 0.15   # m
KP = 10.0       # 1/s
DAMPING = 0.02  # m, damped least squares
LAMBDA_END = 2.0 * np.pi


class PandaCircle:
    """Horizontal circle of radius RADIUS through the start position: p(lambda), dp/dlambda (m, m)."""

    def __init__(self, start):
        self.start = np.asarray(start, dtype=float)
        self.centre = self.start - np.array([RADIUS, 0.0, 0.0])

    def f(self, lam):
        return self.centre + RADIUS * np.array([np.cos(lam), np.sin(lam), 0.0])

    def df_dlambda(self, lam):
        return RADIUS * np.array([-np.sin(lam), np.cos(lam), 0.0])


class PandaController:
    """One sample: ``q(k), lambda_dot(k) -> (q_dot_d, q_dot_ds)``, then ``lambda += Ts lambda_dot``."""

    def __init__(self, sample_time, q0=Q0):
        self.robot = rtb.models.Panda()
        self.sample_time = float(sample_time)
        self.q = np.array(q0, dtype=float)      # the integrator plant's state
        self.path = PandaCircle(self.position(self.q))
        self.lam = 0.0

    def position(self, q):
        return self.robot.fkine(q).t

    def parts(self, q, lam):
        """``(T, F, e)``: q_dot_d = T lambda_dot + F, with T = J# df/dlambda, F = J# Kp e."""
        jac = self.robot.jacob0(q)[:3]          # position rows, 3x7
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + DAMPING ** 2 * np.eye(3))
        error = self.path.f(lam) - self.position(q)
        return pinv @ self.path.df_dlambda(lam), pinv @ (KP * error), error

    @property
    def finished(self):
        return self.lam >= LAMBDA_END - 1e-9

    def step(self, lambda_dot):
        """Controller, saturation and plant for one sample; returns what a log needs."""
        tangent, feedback, error = self.parts(self.q, self.lam)
        q_dot_d = tangent * lambda_dot + feedback
        q_dot_ds = np.clip(q_dot_d, -LIMIT, LIMIT)  # this controller's own saturation
        sample = {'lam': self.lam, 'lambda_dot': float(lambda_dot), 'q': self.q.copy(), 'q_dot_d': q_dot_d,
                  'q_dot_ds': q_dot_ds, 'tangent': tangent, 'feedback': feedback, 'error': error}
        self.q = self.q + self.sample_time * q_dot_ds
        self.lam = min(self.lam + self.sample_time * lambda_dot, LAMBDA_END)
        return sample


def largest_feasible_speed(tangent, feedback, lambda_dot_d):
    """Largest lambda_dot in [0, lambda_dot_d] with |tangent*lambda_dot + feedback| <= LIMIT for every joint."""
    best = lambda_dot_d
    for t, f, lim in zip(tangent, feedback, LIMIT):
        if abs(t) > 1e-12:
            best = min(best, max((np.sign(t) * lim - f) / t, 0.0))
    return best


def stack(samples):
    return {key: np.array([s[key] for s in samples]) for key in samples[0]}


def run_constant(sample_time, lambda_dot, max_steps=100000):
    """The same controller without ROS at a constant lambda_dot (the reference error band)."""
    controller = PandaController(sample_time)
    samples = []
    while not controller.finished and len(samples) < max_steps:
        samples.append(controller.step(lambda_dot))
    return stack(samples)
