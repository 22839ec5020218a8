#!/usr/bin/env python3
"""The supervisor core in a control loop of your own: a 2-joint planar arm tracking a line.

Nothing here comes from this workspace except ``SlidingModeSupervisor``: the arm, the path, the
resolved-rate controller and its per-joint clipping are the user's own (numpy only). Each sample:

    q_dot_d  = J(q)^-1 (dp/dlambda * lambda_dot + Kp (p_ref - p))   resolved rate
    q_dot_ds = clip(q_dot_d, -limit, limit)                        per-joint saturation
    q       += Ts * q_dot_ds,   lambda += Ts * lambda_dot           plant and path
    lambda_dot = supervisor.update(q_dot_d, q_dot_ds)              for the next sample

Run ``python examples/use_from_python.py`` (inside the workspace environment: ``tools/run``);
``--json`` prints the summary as JSON, ``--no-supervisor`` runs at the constant lambda_dot_d
instead, to see what clipping alone does to the path.
"""

import argparse
import json
import sys

import numpy as np

from sm_speed_supervisor.supervisor import SlidingModeSupervisor, chattering_amplitude

LINKS = np.array([0.5, 0.4])          # link lengths, m
LIMIT = np.array([1.0, 1.5])          # joint speed limits, rad/s (clipped at -LIMIT..LIMIT)
START = np.array([0.6, -0.3])         # the line p(lambda) = START + lambda (END - START), m
END = np.array([0.3, 0.6])
TS = 0.002                            # sample time, s
KP = 20.0                             # error gain, 1/s
A_F = 20.0                            # supervisor filter bandwidth, rad/s (a_f Ts = 0.04 < 1)


def forward(q):
    """End-effector position, shape (2,), m, and its Jacobian, shape (2, 2), m/rad."""
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    c12, s12 = np.cos(q[0] + q[1]), np.sin(q[0] + q[1])
    p = np.array([LINKS[0] * c1 + LINKS[1] * c12, LINKS[0] * s1 + LINKS[1] * s12])
    jac = np.array([[-LINKS[0] * s1 - LINKS[1] * s12, -LINKS[1] * s12],
                    [LINKS[0] * c1 + LINKS[1] * c12, LINKS[1] * c12]])
    return p, jac


def inverse(p):
    """Joint angles (elbow up) that put the end effector at ``p``, rad."""
    c2 = (p @ p - LINKS @ LINKS) / (2.0 * LINKS[0] * LINKS[1])
    q2 = -np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(p[1], p[0]) - np.arctan2(LINKS[1] * np.sin(q2), LINKS[0] + LINKS[1] * np.cos(q2))
    return np.array([q1, q2])


class PlanarArmLoop:
    """The user's own loop: arm, line, resolved-rate controller, clipping and plant; one :meth:`step` per sample."""

    def __init__(self, lambda_dot_d=1.0):
        self.lambda_dot_d = lambda_dot_d
        self.q = inverse(START)                                # start on the line
        self.lam = 0.0
        self.tangent = END - START                             # dp/dlambda, m
        self.log = {k: [] for k in ('lam', 'lambda_dot', 'q_dot_d', 'q_dot_ds', 'error', 'band')}

    @property
    def finished(self):
        return self.lam >= 1.0

    def step(self, lambda_dot):
        """Sample k at path speed ``lambda_dot`` (1/s): returns ``(q_dot_d, q_dot_ds)``, rad/s, shape (2,)."""
        p, jac = forward(self.q)
        error = START + self.lam * self.tangent - p
        jac_inv = np.linalg.inv(jac)
        q_dot_d = jac_inv @ (self.tangent * lambda_dot + KP * error)   # resolved rate
        q_dot_ds = np.clip(q_dot_d, -LIMIT, LIMIT)                      # the user's saturation
        band = chattering_amplitude(jac_inv @ self.tangent, A_F, TS, self.lambda_dot_d)  # eq. (23)
        for key, value in (('lam', self.lam), ('lambda_dot', lambda_dot), ('q_dot_d', q_dot_d),
                           ('q_dot_ds', q_dot_ds), ('error', np.linalg.norm(error)), ('band', band)):
            self.log[key].append(value)
        self.q = self.q + TS * q_dot_ds                                 # plant
        self.lam = min(self.lam + TS * lambda_dot, 1.0)                 # path
        return q_dot_d, q_dot_ds

    def result(self):
        log = {k: np.array(v) for k, v in self.log.items()}
        log['lambda_end'] = self.lam
        return log


def run(lambda_dot_d=1.0, supervised=True, max_time=30.0):
    """Track the line once; returns per-sample arrays (lam, lambda_dot, q_dot_d, q_dot_ds, error, band)."""
    sup = SlidingModeSupervisor(a_f=A_F, sample_time=TS, lambda_dot_d=lambda_dot_d)
    arm = PlanarArmLoop(lambda_dot_d)
    lambda_dot = sup.lambda_dot if supervised else lambda_dot_d   # 0 at start: f_SM(0) = 0
    for _ in range(int(max_time / TS)):
        if arm.finished:
            break
        q_dot_d, q_dot_ds = arm.step(lambda_dot)
        if supervised:
            lambda_dot = sup.update(q_dot_d, q_dot_ds)             # lambda_dot(k+1)
    return arm.result()


def summary(log):
    """What the run did, in plain numbers (JSON-friendly)."""
    over = np.abs(log['q_dot_d']) - LIMIT
    return {
        'samples': int(log['lam'].size),
        'final_lambda': float(log['lambda_end']),
        'time_s': float(log['lam'].size * TS),
        'max_abs_q_dot_ds': np.max(np.abs(log['q_dot_ds']), axis=0).tolist(),
        'limit': LIMIT.tolist(),
        'max_excess_q_dot_d': np.max(over, axis=0).tolist(),
        'max_excess_over_band': np.max(over - log['band'], axis=0).tolist(),
        'max_path_error_m': float(np.max(log['error'])),
        'mean_lambda_dot': float(np.mean(log['lambda_dot'])),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--lambda-dot-d', type=float, default=1.0, help='desired path speed, 1/s (default 1)')
    parser.add_argument('--no-supervisor', action='store_true', help='constant lambda_dot_d, clipping only')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    args = parser.parse_args(argv)
    try:
        log = run(args.lambda_dot_d, supervised=not args.no_supervisor)
    except ValueError as exc:  # e.g. lambda_dot_d <= 0
        print(f'error: {exc}', file=sys.stderr)
        return 2
    result = summary(log)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"lambda reached {result['final_lambda']:.4f} in {result['time_s']:.3f} s "
              f"(mean lambda_dot {result['mean_lambda_dot']:.3f} 1/s)")
        print(f"peak |q_dot_ds| {np.round(result['max_abs_q_dot_ds'], 4).tolist()} rad/s, "
              f"limits {result['limit']}")
        print(f"largest path error {result['max_path_error_m'] * 1000:.2f} mm")
    return 0


if __name__ == '__main__':
    sys.exit(main())
