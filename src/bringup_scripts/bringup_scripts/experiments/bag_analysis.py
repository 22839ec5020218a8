"""Rebuild a run's :class:`Trace` from its MCAP bag alone (``sm_analyze`` and the graph engine).

Samples are aligned by header stamp (k * Ts in lock-step). The supervisor's state stamped k is
what it computed from sample k's pair, i.e. the f_SM and u used at sample k+1.

Report, never fill: a value whose message is not in the bag is NaN in the trace and counted in
``trace.incomplete``, with one exception, exact by construction: in lock-step the simulator
publishes the command it applied at sample k as joint_states (k+1).velocity (``KinematicPlant``
copies the float64 values, CDR carries them bit for bit), so a missing joint_speed_saturated (k)
is taken from there. Nothing else is reconstructed: f_SM = lambda_dot / lambda_dot_d is not exact
in floating point (several f_SM give the same product), and u and f_SM would need the supervisor
re-run, a model rather than a measurement.
"""

import json

import numpy as np

from sm_bag import RECOVER_METADATA, BagError, bag_topics, iter_metadata, read
from .scenarios import CaseConfig
from .trace import Trace

#: Name of the MCAP metadata record holding the run's CaseConfig as JSON.
RUN_METADATA = 'sm_speed_supervisor.run'
_STATE = '/controller_state'
_JOINT_STATES = '/joint_states'
_SATURATED = '/joint_speed_saturated'
_SUPERVISOR = '/supervisor_state'


def run_config(path):
    """The :class:`CaseConfig` recorded in a bag's ``sm_speed_supervisor.run`` metadata record.

    :raises BagError: unreadable bag, no such record, or a record that is not a CaseConfig
    """
    for name, values in iter_metadata(path):
        if name == RUN_METADATA:
            try:
                return CaseConfig.from_dict(json.loads(values['config']))
            except (KeyError, TypeError, ValueError) as exc:
                raise BagError(f'bag {path}: the {RUN_METADATA!r} metadata record is not a run '
                               f'configuration: {type(exc).__name__}: {exc}') from None
    raise BagError(f'bag {path} has no {RUN_METADATA!r} metadata record: not recorded by sm_paper')


#: Types trace_from_bag expects (a bag with others cannot be a run of this graph).
TOPIC_TYPES = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/joint_speed_desired': 'sensor_msgs/msg/JointState',
    '/joint_speed_saturated': 'sensor_msgs/msg/JointState',
    _STATE: 'sensor_msgs/msg/JointState',
    '/supervisor_state': 'sensor_msgs/msg/JointState',
}
#: controller_state.position: lambda, lambda_dot, f_dir, |det J|, p_ref (6), error (6).
_STATE_LENGTH = 16


def check_topic_types(path, namespace=''):
    """Raise BagError if a topic trace_from_bag reads (under ``namespace``) has another type in the bag."""
    types = bag_topics(path)
    for topic, expected in TOPIC_TYPES.items():
        topic = namespace + topic
        found = types.get(topic)
        if found is not None and found != expected:
            raise BagError(f'bag {path}: topic {topic} has type {found}, expected {expected}')


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def recovered_from_damage(path) -> bool:
    """True if the bag was written by sm_bag_recover from a damaged source (its run may be cut short)."""
    return any(name == RECOVER_METADATA and values.get('complete') == 'false'
               for name, values in iter_metadata(path))


#: Topics with one message per sample, stamped with the sample's joint state.
_PER_SAMPLE = tuple(TOPIC_TYPES)


def _sample_ranges(indexes):
    """Sorted sample indexes as ``[[first, last], ...]`` runs."""
    ranges = []
    for k in indexes:
        if ranges and k == ranges[-1][1] + 1:
            ranges[-1][1] = k
        else:
            ranges.append([k, k])
    return ranges


#: Exit status of sm_analyze and sm_paper when a sample is incomplete (without --allow-incomplete).
EXIT_INCOMPLETE = 3


def describe_incomplete(trace, limit=3):
    """``200 of 5213 samples incomplete (/supervisor_state samples 0-199)``, or '' if none is."""
    if not trace.incomplete['count']:
        return ''
    parts = []
    for topic, ranges in trace.incomplete['topics'].items():
        shown = ', '.join(f'{a}' if a == b else f'{a}-{b}' for a, b in ranges[:limit])
        more = f' and {len(ranges) - limit} more ranges' if len(ranges) > limit else ''
        parts.append(f'{topic} samples {shown}{more}')
    return f'{trace.incomplete["count"]} of {len(trace)} samples incomplete ({"; ".join(parts)})'


def _grid(path, by_topic, sample_ns, lockstep):
    """The run's sample stamps, ns.

    Lock-step: k * Ts for every k the loop ran. The controller's and the supervisor's messages carry
    the stamp of the joint state they used, and the simulator publishes joint_states (k+1) only after
    the command of sample k, so sample k ran if any topic has it or joint_states has k+1 (the
    simulator's last joint_states, after the last command, is not a sample). Real time: the stamps of
    the controller's and the supervisor's messages (the simulator ticks before the controller starts
    and after it ends; a tick the controller did not sample is not a sample of the loop).
    """
    answers = [t for t in _PER_SAMPLE if t != _JOINT_STATES]
    if not lockstep:
        return sorted(set().union(*(by_topic[t] for t in answers)))
    last = -1
    for topic in _PER_SAMPLE:
        for stamp in by_topic[topic]:
            k, rest = divmod(stamp, sample_ns)
            if rest or k < 0:
                raise BagError(f'bag {path}: {topic} has a message stamped {stamp} ns, not a multiple of '
                               f'Ts = {sample_ns} ns: not a lock-step run')
            last = max(last, k - 1 if topic == _JOINT_STATES else k)
    return [k * sample_ns for k in range(last + 1)]


def _joint_count(path, by_topic):
    lengths = {len(m.position) for m in by_topic[_JOINT_STATES].values()}
    lengths |= {len(m.velocity) for t in ('/joint_speed_desired', _SATURATED) for m in by_topic[t].values()}
    if len(lengths) != 1 or 0 in lengths:
        raise BagError(f'bag {path}: joint_states positions and joint speeds have {sorted(lengths)} values: '
                       'not a run of this graph')
    return lengths.pop()


def trace_from_bag(path, config=None, lockstep=True, check_crcs=True, namespace=''):
    """A :class:`Trace` with the same fields the batch engine records; time starts at the first sample.

    ``lockstep``: samples are k * Ts for every k the loop ran; otherwise (real time) the samples the
    controller took. A value missing from the bag is NaN, never a default (module docstring);
    ``trace.incomplete`` is ``{'count': rows with a NaN value, 'topics': {topic: [[k0, k1], ...]}}``,
    the samples whose message on each topic is missing (supervisor_state k is used at row k+1).
    A bag recovered from a damaged one (:func:`recovered_from_damage`) is a partial run
    (``trace.partial``): the samples after its last complete one, where the cut split a sample, are
    left out (``trace.dropped_last``).
    ``check_crcs``: as :func:`.bag.read` (False: ``sm_analyze --ignore-crc``).
    ``namespace``: the graph's namespace, e.g. ``/robot_1`` (a fleet's bag: ``experiments.fleet``).
    """
    config = run_config(path) if config is None else config
    namespace = namespace.rstrip('/')
    check_topic_types(path, namespace)
    by_topic = {t: {} for t in _PER_SAMPLE}
    for item in read(path, [namespace + t for t in _PER_SAMPLE], check_crcs=check_crcs):
        by_topic[item.topic[len(namespace):]][_stamp(item.msg)] = item.msg
    if not by_topic[_STATE]:
        raise BagError(f'bag {path} has no {_STATE} messages')
    sample_ns = int(round(config.sample_time * 1e9))  # as the simulator stamps (ros_io.seconds_to_ns)
    stamps = _grid(path, by_topic, sample_ns, lockstep)
    partial = recovered_from_damage(path)
    dropped = 0
    if partial:
        measured = (_JOINT_STATES, '/joint_speed_desired', _SATURATED, _STATE)
        complete = [i for i, s in enumerate(stamps) if all(s in by_topic[t] for t in measured)]
        keep = complete[-1] + 1 if complete else 0
        dropped, stamps = len(stamps) - keep, stamps[:keep]
    if not stamps:
        raise BagError(f'bag {path} has no complete sample')
    n = _joint_count(path, by_topic)
    missing = {t: [] for t in _PER_SAMPLE}

    def vector(topic, stamp, index, field, width):
        msg = by_topic[topic].get(stamp)
        if msg is None:
            missing[topic].append(index)
            return np.full(width, np.nan)
        return np.asarray(getattr(msg, field), dtype=float)

    trace = Trace.empty(n)
    c = trace.columns
    rows_missing = 0
    for i, stamp in enumerate(stamps):
        counts = sum(map(len, missing.values()))
        q = vector(_JOINT_STATES, stamp, i, 'position', n)
        q_dot_d = vector('/joint_speed_desired', stamp, i, 'velocity', n)
        applied = by_topic[_JOINT_STATES].get(stamp + sample_ns) if lockstep else None
        if stamp not in by_topic[_SATURATED] and applied is not None:
            q_dot_ds = np.asarray(applied.velocity, dtype=float)  # exact (module docstring)
        else:
            q_dot_ds = vector(_SATURATED, stamp, i, 'velocity', n)
        values = vector(_STATE, stamp, i, 'position', _STATE_LENGTH)
        if not config.supervised:
            f_sm, u = 1.0, 1.0
        elif i == 0:
            f_sm, u = 0.0, 1.0  # the supervisor's initial state: sample 0 uses lambda_dot = 0
        else:
            f_sm, u = vector(_SUPERVISOR, stamps[i - 1], i - 1, 'position', 2)[:2]
        if len(values) != _STATE_LENGTH or not (len(q) == len(q_dot_d) == len(q_dot_ds) == n):
            raise BagError(f'bag {path}: sample at t={stamp} ns has {len(values)} controller_state '
                           f'values (expected {_STATE_LENGTH}) and {len(q)}/{len(q_dot_d)}/'
                           f'{len(q_dot_ds)} joint values: not a run of this graph')
        rows_missing += sum(map(len, missing.values())) > counts
        c['t'].append((stamp - stamps[0]) / 1e9)
        c['lam'].append(values[0])
        c['lambda_dot'].append(values[1])
        c['f_dir'].append(values[2])
        c['abs_det'].append(values[3])
        c['p_ref'].append(values[4:10])
        c['error'].append(values[10:16])
        c['p'].append(values[4:10] - values[10:16])
        c['q'].append(q)
        c['q_dot_d'].append(q_dot_d)
        c['q_dot_ds'].append(q_dot_ds)
        c['f_sm'].append(float(f_sm))
        c['u'].append(float(u))
    last = len(stamps) - 1
    # NaN (an unmeasured last sample) compares False: not known to have finished.
    lam_next = min(c['lam'][last] + config.sample_time * c['lambda_dot'][last], config.lambda_end)
    finished = bool(lam_next >= config.lambda_end - 1e-9)
    trace.incomplete = {'count': int(rows_missing),
                        'topics': {t: _sample_ranges(ks) for t, ks in missing.items() if ks}}
    trace.partial = partial
    trace.dropped_last = dropped
    return trace.finish(end_time=c['t'][last] + config.sample_time, finished=finished)
