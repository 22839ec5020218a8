"""A run's per-sample record and the figures computed from it (numpy only).

Both engines produce a :class:`Trace`: the batch engine directly, the graph engine by reading the
MCAP bag back (``bag_analysis``). :func:`summarize` is the one place results are computed.
"""

import warnings
from dataclasses import dataclass, field

import numpy as np

#: Per-sample fields: name -> width (None: scalar).
FIELDS = {
    't': None, 'lam': None, 'lambda_dot': None, 'f_sm': None, 'u': None, 'f_dir': None,
    'abs_det': None, 'q': 'n', 'q_dot_d': 'n', 'q_dot_ds': 'n', 'p': 6, 'p_ref': 6, 'error': 6,
}


@dataclass
class Trace:
    """Samples k = 0..N-1 of one run; ``end_time`` is when lambda reached its end (or the run stopped)."""

    n_joints: int
    columns: dict = field(default_factory=dict)
    end_time: float = float('nan')
    finished: bool = False
    #: samples with a value not in the bag (NaN there): ``{'count': N, 'topics': {topic: [[k0, k1], ...]}}``
    incomplete: dict = field(default_factory=lambda: {'count': 0, 'topics': {}})
    partial: bool = False     #: from a bag recovered from a damaged one (sm_bag_recover): the run may be cut short
    dropped_last: int = 0     #: incomplete samples at the end of such a bag, left out

    @classmethod
    def empty(cls, n_joints):
        return cls(n_joints, {name: [] for name in FIELDS})

    def append(self, t, q, step, f_sm, u):
        """Record one controller sample (a ``ControlStep``) with the supervisor state it used."""
        c = self.columns
        c['t'].append(t)
        c['lam'].append(step.lam)
        c['lambda_dot'].append(step.lambda_dot)
        c['f_sm'].append(f_sm)
        c['u'].append(u)
        c['f_dir'].append(step.f_dir)
        c['abs_det'].append(step.abs_det)
        c['q'].append(np.array(q, dtype=float))
        c['q_dot_d'].append(step.q_dot_d)
        c['q_dot_ds'].append(step.q_dot_ds)
        c['p'].append(step.p)
        c['p_ref'].append(step.p_ref)
        c['error'].append(step.error)

    def finish(self, end_time, finished):
        """Freeze the lists into arrays."""
        self.columns = {name: np.array(values, dtype=float) for name, values in self.columns.items()}
        self.end_time = float(end_time)
        self.finished = bool(finished)
        return self

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns['t'])

    def save_npz(self, path):
        np.savez_compressed(path, end_time=self.end_time, finished=self.finished,
                            n_joints=self.n_joints, **self.columns)

    @classmethod
    def load_npz(cls, path):
        data = np.load(path)
        columns = {name: data[name] for name in FIELDS}
        return cls(int(data['n_joints']), columns, float(data['end_time']), bool(data['finished']))


def rms(values, axis=0):
    """Root mean square over the measured (non-NaN) values."""
    return np.sqrt(np.nanmean(np.square(values), axis=axis))


def _measured(value):
    """A float for results.json, None where nothing was measured (NaN)."""
    value = float(value)
    return None if np.isnan(value) else value


def _nanmax_abs(values):
    with np.errstate(invalid='ignore'):
        finite = np.where(np.isnan(values), -np.inf, np.abs(values))
    return [_measured(v) if np.isfinite(v) else None for v in np.max(finite, axis=0)]


def moving_time(trace):
    """From the first sample with ``lambda_dot > 0`` to lambda's end, s (None if it never moved or finished)."""
    moving = np.flatnonzero(trace['lambda_dot'] > 0.0)
    if not trace.finished or not moving.size:
        return None
    return float(trace.end_time - trace['t'][moving[0]])


def summarize(trace, config):
    """The results.json object of one run (schema in docs/paper.md).

    A trace with unmeasured (NaN) values: the statistics are over the measured rows (a difference
    over the rows measured on both sides); a figure with nothing measured is None.
    """
    lambda_dot = trace['lambda_dot']
    moving = np.flatnonzero(lambda_dot > 0.0)
    error = trace['error']
    with np.errstate(invalid='ignore'), warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # a column with nothing measured: NaN, then None
        rms_e = rms(error)
        rms_norm = rms(np.linalg.norm(error, axis=1))
    t_move = float(trace['t'][moving[0]]) if moving.size else None
    # The robot is at rest before sample 0, so the first command is an acceleration from 0 too.
    q_dot_ds = np.vstack([np.zeros((1, trace['q_dot_ds'].shape[1])), trace['q_dot_ds']])
    q_ddot_ds = np.diff(q_dot_ds, axis=0) / config.sample_time
    return {
        'scenario': config.scenario,
        'case': config.case,
        'label': f'case {config.case}',
        'completion_time_s': trace.end_time if trace.finished else None,
        't_move_s': t_move,
        'moving_time_s': moving_time(trace),
        'rms': {**{f'e{i + 1}': _measured(rms_e[i]) for i in range(6)},
                'norm': _measured(rms_norm)},
        'max_abs_qdot_ds': _nanmax_abs(trace['q_dot_ds']),
        'max_abs_qddot_ds': _nanmax_abs(q_ddot_ds),
        'lambda_dot_total_variation': float(np.nansum(np.abs(np.diff(lambda_dot)))),
        'final_error_norm': _measured(np.linalg.norm(error[-1])),
        'samples': len(trace),
        'sample_time_s': config.sample_time,
        'partial': bool(trace.partial),
        'incomplete_samples': trace.incomplete,
    }
