"""Rebuild a run's :class:`Trace` from its MCAP bag alone (``sm_analyze`` and the graph engine).

Samples are aligned by header stamp (k * Ts in lock-step). The supervisor's state stamped k is
what it computed from sample k's pair, i.e. the f_SM and u used at sample k+1.
"""

import json

import numpy as np

from .bag import BagError, iter_bag
from .scenarios import CaseConfig
from .trace import Trace

#: Name of the MCAP metadata record holding the run's CaseConfig as JSON.
RUN_METADATA = 'sm_speed_supervisor.run'
_STATE = '/controller_state'


def run_config(path):
    """The :class:`CaseConfig` recorded in a bag's ``sm_speed_supervisor.run`` metadata record."""
    from mcap.reader import make_reader

    from .bag import mcap_files
    for file in mcap_files(path):
        with open(file, 'rb') as stream:
            try:
                for record in make_reader(stream).iter_metadata():
                    if record.name == RUN_METADATA:
                        values = json.loads(record.metadata['config'])
                        values['path_start'] = tuple(values['path_start'])
                        values['robot_start'] = tuple(values['robot_start'])
                        return CaseConfig(**values)
            except BagError:
                raise
            except Exception as exc:  # the mcap reader raises many kinds on a damaged file
                raise BagError(f'cannot read metadata of {file}: {type(exc).__name__}: {exc}') from exc
    raise BagError(f'bag {path} has no {RUN_METADATA!r} metadata record: not recorded by sm_paper')


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def trace_from_bag(path, config=None, strict=True):
    """A :class:`Trace` with the same fields the batch engine records; time starts at the first sample.

    ``strict``: every sample must be complete (lock-step); otherwise incomplete ones are skipped.
    """
    config = run_config(path) if config is None else config
    topics = ['/joint_states', '/joint_speed_desired', '/joint_speed_saturated', _STATE, '/supervisor_state']
    by_topic = {t: {} for t in topics}
    for item in iter_bag(path, topics):
        by_topic[item.topic][_stamp(item.msg)] = item.msg
    states = by_topic[_STATE]
    if not states:
        raise BagError(f'bag {path} has no {_STATE} messages')
    stamps = sorted(states)
    n = None
    trace = Trace.empty(0)
    c = trace.columns
    f_sm, u = (0.0, 1.0) if config.supervised else (1.0, 1.0)
    skipped = 0
    for stamp in stamps:
        try:
            q = by_topic['/joint_states'][stamp].position
            q_dot_d = by_topic['/joint_speed_desired'][stamp].velocity
            q_dot_ds = by_topic['/joint_speed_saturated'][stamp].velocity
        except KeyError:
            # Lock-step bags are complete (the start barrier); a real-time graph may start before
            # the recorder has matched every publisher.
            if strict:
                raise BagError(f'bag {path}: sample at t={stamp} ns is incomplete') from None
            skipped += 1
            continue
        values = np.asarray(states[stamp].position, dtype=float)
        n = len(q)
        c['t'].append((stamp - stamps[0]) / 1e9)
        c['lam'].append(values[0])
        c['lambda_dot'].append(values[1])
        c['f_dir'].append(values[2])
        c['abs_det'].append(values[3])
        c['p_ref'].append(values[4:10])
        c['error'].append(values[10:16])
        c['p'].append(values[4:10] - values[10:16])
        c['q'].append(np.asarray(q, dtype=float))
        c['q_dot_d'].append(np.asarray(q_dot_d, dtype=float))
        c['q_dot_ds'].append(np.asarray(q_dot_ds, dtype=float))
        c['f_sm'].append(f_sm)
        c['u'].append(u)
        sup = by_topic['/supervisor_state'].get(stamp)
        if sup is not None:  # what the supervisor made of this sample is used at the next one
            f_sm, u = float(sup.position[0]), float(sup.position[1])
    trace.n_joints = n
    if not c['t']:
        raise BagError(f'bag {path} has no complete sample')
    last = len(c['t']) - 1
    lam_next = min(c['lam'][last] + config.sample_time * c['lambda_dot'][last], config.lambda_end)
    finished = lam_next >= config.lambda_end - 1e-9
    trace.skipped_samples = skipped
    return trace.finish(end_time=c['t'][last] + config.sample_time, finished=finished)
