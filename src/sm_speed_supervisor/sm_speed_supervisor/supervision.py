"""What the supervisor node does in every mode (no rclpy): pairs in, eq. (17)-(22), state, stale watch, sources.

:class:`Supervision` holds it; ``modes`` adds each mode's behaviour (``modes.runtime_class`` chooses
the class the node runs). They answer through an :class:`Outputs` the node implements.
"""

import dataclasses
import math

import numpy as np

from sm_runtime import validation
from sm_runtime.liveness import InputWatch, PeriodCheck, resolve_max_deceleration, resolve_stale_timeout, seconds_to_ns, stop_step
from .override import STAMPED_NAME, SpeedOverride, check_override
from .pairing import INPUT_BUDGET, INPUTS, PAIR_TOPIC, Half, InputBudget, StampPairer, time_base
from .supervisor import SlidingModeSupervisor

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
#: The topics of the operator's override (their rejections are counted under these names).
OVERRIDE_TOPIC, OVERRIDE_STAMPED_TOPIC = 'speed_override', 'speed_override_stamped'
#: override_acceleration 0: s rises from 0 to 1 in this long, s (slow beside the filter, so eq. 22 keeps up).
DEFAULT_OVERRIDE_RISE_S = 2.0
#: Consumers are recounted this often (steady clock) while some subscriber is not a known consumer: a
#: node's publishers may reach the graph cache after its subscription matched.
CONSUMER_RECOUNT_NS = 50_000_000


class Outputs:
    """What the node provides to a mode class: its publishers, graph queries and logger (duck-typed)."""

    def path_speed(self, lambda_dot, stamp_ns, stamped_first):
        """Publish ``path_speed`` and ``path_speed_stamped`` (the stamp of the pair it answers)."""

    def state(self, stamp_ns, names, values):
        """Publish ``supervisor_state``."""

    def diagnostics(self, level, message, key_values):
        """Publish /diagnostics."""

    def holding(self):
        """Lock-step: True while the start handshake holds the first answer."""
        return False

    def clocks(self, steady_ns):
        """``[(name, ns)]``: the clocks ``stamp_window`` compares stamps with."""
        return []

    def subscribers(self):
        """Subscriptions matched by path_speed and path_speed_stamped (a cheap count)."""
        return 0

    def consumer_endpoints(self):
        """``(reader nodes of path_speed(_stamped), writer nodes of joint_speed_desired)``: sets of names."""
        return set(), set()

    def flush(self, lockstep):
        """Shutdown: wait until the readers acknowledged what was sent."""


class ConsumerCount:
    """Consumers of the path speed: subscriber nodes that also publish joint_speed_desired, from the graph.

    The graph is queried on a change of the subscription count, and every ``CONSUMER_RECOUNT_NS`` while
    some subscriber is not a known consumer; otherwise the last count stands.
    """

    def __init__(self):
        self.subscribers = 0
        self.recount_ns = 0

    def count(self, now_ns, subscribers, known, endpoints):
        """:param known: the consumers counted last; :param endpoints: () -> (readers, writers)."""
        if subscribers == self.subscribers and (subscribers == known or now_ns < self.recount_ns):
            return known if subscribers else 0
        self.subscribers, self.recount_ns = subscribers, now_ns + CONSUMER_RECOUNT_NS
        readers, writers = endpoints()
        return len(set(readers) & set(writers))


def competing_source(publishers):
    """The first input (of ``{topic: publisher count}``) with more than one publisher, or None."""
    return next((topic for topic in INPUTS if publishers.get(topic, 0) > 1), None)


class Supervision:
    """What every mode shares: inputs paired and checked, eq. (17)-(22) through the core, state, stale watch.

    :param values: the node's parameters ``{name: value}`` (checked by its spec)
    :param out: the node's :class:`Outputs`
    :param log: a logger with ``info``/``warning``/``error(text, throttle_duration_sec=...)``
    :param now_ns: () -> the steady clock, ns
    """
    stamped_first = False  # path_speed_stamped before path_speed
    event_driven = True    # each pair is answered at once
    budgeted = False       # inputs read within INPUT_BUDGET, the newest few kept, timers spun first
    start_hold = False     # the first answer waits for the start handshake (lock-step)
    replay_refused = False  # after a gap, the refused halves are offered again (lock-step)

    def __init__(self, values, out, log, now_ns):
        p = values
        self.out, self.log, self.now_ns = out, log, now_ns
        self.core = SlidingModeSupervisor(p['a_f'], p['sample_time'], p['lambda_dot_d'], p['sigma_tolerance'],
                                          switching=p['switching'], sigma_boundary=p['sigma_boundary'])
        self.joint_names = [] if list(p['joint_names']) in ([], ['']) else list(p['joint_names'])
        self.live = {}
        self._store_live(p)
        # No names: learnt from the first accepted pair, and again after a gap of the stale timeout.
        self.pairer = StampPairer(self.joint_names or None, gap_ns=self.stale_timeout_ns(),
                                  stamp_window_ns=self.stamp_window_ns(), jump_samples=p['stamp_jump'],
                                  jump_ns=seconds_to_ns(p['stamp_jump_time']))
        self.monitor = validation.InputMonitor(log.warning)
        self.watch = InputWatch(self.stale_timeout_ns())
        self.period_check = PeriodCheck(seconds_to_ns(p['sample_time']))
        self.budget = InputBudget(*INPUT_BUDGET) if self.budgeted else None
        self.input_publishers = {topic: 0 for topic in INPUTS}
        self.override = SpeedOverride()
        self.pairs = self.sliding_pairs = self.window_pairs = 0
        self.state_names = None
        self.state_decimation = 1
        self.answer_stamp_ns = 0  # the stamp of the pair the path speed answers (0 before the first)
        self.diagnostics_period_ns = seconds_to_ns(p['diagnostics_period'])
        self.diagnostics_due_ns = now_ns() + self.diagnostics_period_ns

    # parameters --------------------------------------------------------------------------------
    def set_live(self, values):
        """Apply an accepted change of the live parameters."""
        self._store_live(values)
        self.watch.freshness.timeout_ns = self.pairer.gap_ns = self.stale_timeout_ns()
        self.pairer.stamp_window_ns = self.stamp_window_ns()

    def _store_live(self, values):
        self.core.a_f = float(values['a_f'])
        self.core.lambda_dot_d = float(values['lambda_dot_d'])
        self.core.sigma_tolerance = float(values['sigma_tolerance'])
        self.live = {k: float(values[k]) for k in ('max_deceleration', 'lockstep_stale_timeout', 'input_limit',
                                                   'stamp_window', 'override_acceleration')}
        self.live['stale_timeout'] = resolve_stale_timeout(values['stale_timeout'], self.core.sample_time)

    def stale_timeout_ns(self):
        return seconds_to_ns(self.live['stale_timeout'])

    def stamp_window_ns(self):
        return None

    def max_deceleration(self):
        return resolve_max_deceleration(self.live['max_deceleration'], self.core.lambda_dot_d, self.core.sample_time)

    def override_acceleration(self):
        """How fast the override raises lambda_dot_d * s at most, path units/s^2 (0: DEFAULT_OVERRIDE_RISE_S to full)."""
        value = self.live['override_acceleration']
        return value if value > 0.0 else self.core.lambda_dot_d / DEFAULT_OVERRIDE_RISE_S

    # the operator's override ---------------------------------------------------------------------
    def on_override(self, value):
        """A ``speed_override`` value: in force from the next sample (pair answered, tick), or rejected (counted)."""
        rejection = check_override(value)
        if rejection is not None:
            self.monitor.reject(OVERRIDE_TOPIC, rejection)
            return
        self.override.command(float(value))

    def on_override_stamped(self, msg):
        """A ``speed_override_stamped`` JointState (name [speed_override], position [s]): in force from the answer
        to the first pair stamped at or after its stamp."""
        rejection = validation.check_vector(msg.position, msg.name, field='position', expected_names=[STAMPED_NAME])
        rejection = rejection or check_override(msg.position[0])
        if rejection is not None:
            self.monitor.reject(OVERRIDE_STAMPED_TOPIC, rejection)
            return
        self.override.command(float(msg.position[0]), msg.stamp_ns, self.answer_stamp_ns if self.pairs else None)

    def set_paused(self, paused):
        """``~/pause``: s ramps to 0 (True) or back to the commanded value (False); returns the reply's message."""
        self.override.pause(paused)
        self.log.info(f'{"paused" if paused else "resumed"}: the speed override ramps to {self.override.target:.4g}')
        return f'speed override ramps to {self.override.target:.4g}'

    def set_active(self, active, at_once=False):
        """The managed node's activation: inactive, s ramps to 0 at max_deceleration (``at_once``: is 0) and
        holds it; active, f_SM starts from 0 (eq. 22) and s rises to the commanded value."""
        if active:
            self.core.reset(0.0)
        elif at_once:
            self.override.s = 0.0
        self.override.held = not active

    def with_override(self, lambda_dot, new_sample):
        """``lambda_dot = f_SM * lambda_dot_d * s``; ``new_sample`` (a pair answered, a timer tick): s first takes
        its step toward its target. The stale and shutdown ramps hold s (they ramp f_SM)."""
        if not new_sample:
            return lambda_dot * self.override.s
        scale = self.core.sample_time / self.core.lambda_dot_d
        s = self.override.step(self.answer_stamp_ns, self.max_deceleration() * scale,
                               self.override_acceleration() * scale)
        return lambda_dot * s

    # inputs ------------------------------------------------------------------------------------
    def take_input(self):
        """False: the input budget of this window is spent (the message is dropped undecoded, counted)."""
        return self.budget is None or self.budget.take(self.now_ns())

    def reject_malformed(self, index, error):
        self.monitor.reject(INPUTS[index], validation.Rejection('malformed', str(error)))

    def on_input(self, msg, index):
        """:param msg: joint_state_cdr.JointStateData of input ``index`` (0: q_dot_d, 1: q_dot_ds)"""
        now = self.now_ns()
        if now >= self.diagnostics_due_ns:  # an input flood must not hold /diagnostics back (FIFO executor)
            self.publish_diagnostics()
        clocks = self.out.clocks(now) if self.pairer.stamp_window_ns is not None else ()
        outcome = self.pairer.add(index, msg.stamp_ns, Half(msg.name, msg.velocity, msg), self.live['input_limit'],
                                  now, tuple(c for _, c in clocks))
        if outcome.rejection is not None and outcome.rejection.reason == 'stamp_window':
            base = time_base(msg.stamp_ns, clocks, self.pairer.stamp_window_ns)
            outcome = dataclasses.replace(outcome, rejection=outcome.rejection._replace(
                detail=f'{outcome.rejection.detail}; the stream seems to use {base} (stamp_window: 0 turns the '
                       'check off)'))
        self.on_outcome(outcome)

    def on_outcome(self, outcome):
        for rejection in outcome.discarded:
            self.monitor.reject(PAIR_TOPIC, rejection)
        if outcome.rejection is not None:
            self.monitor.reject(outcome.topic, outcome.rejection)
        if outcome.pair is not None:
            pair = outcome.pair
            self.on_pair(pair.stamp_ns, pair.desired.payload, pair.saturated.payload)

    def on_pair(self, stamp_ns, desired, saturated):
        self.process_pair(stamp_ns, desired, saturated)

    # one sample --------------------------------------------------------------------------------
    def process_pair(self, stamp_ns, desired, saturated):
        if self.watch.arrived(self.now_ns()):
            self.inputs_back()
        f_sm_before = self.core.f_sm
        lambda_dot = self.checked(self.core.update(desired.velocity, saturated.velocity))
        u, sigma = self.core.u, self.core.sigma  # what this pair gave, also while held below
        self.answer_stamp_ns = stamp_ns
        held = self.consumer_hold()
        if held:
            lambda_dot = 0.0
        competing = self.competing_sources()
        if competing:
            lambda_dot = self.stop_for_competing_sources(competing, 0.0 if held else f_sm_before)
        self.pairs += 1
        self.window_pairs += 1
        self.sliding_pairs += u == 0.0
        if self.event_driven:
            lambda_dot = self.publish_path_speed(lambda_dot, new_sample=True)
        else:
            lambda_dot *= self.override.s  # the s in force (the tick takes the next step)
        if (self.pairs - 1) % self.state_decimation:
            return
        if self.state_names is None or len(self.state_names) != 3 + len(desired.velocity):
            joints = list(desired.name) or [str(i) for i in range(len(desired.velocity))]
            self.state_names = ['f_sm', 'u', 'lambda_dot'] + [f'sigma/{j}' for j in joints]
        self.out.state(stamp_ns, self.state_names, np.concatenate([[self.core.f_sm, u, lambda_dot], sigma]))

    def inputs_back(self):
        """The inputs were stale until this pair."""

    def consumer_hold(self):
        """True (and f_SM = 0) while a consumer that just matched may not receive yet."""
        return False

    def publish_path_speed(self, lambda_dot, new_sample=False):
        """Publish ``lambda_dot`` (f_SM * lambda_dot_d) scaled by the override; returns the value sent."""
        lambda_dot = self.with_override(lambda_dot, new_sample)
        self.out.path_speed(lambda_dot, self.answer_stamp_ns, self.stamped_first)
        return lambda_dot

    def checked(self, lambda_dot):
        """Last guard before publishing: lambda_dot in [0, lambda_dot_d] and finite, else stop."""
        if math.isfinite(lambda_dot) and 0.0 <= lambda_dot <= self.core.lambda_dot_d:
            return lambda_dot
        self.log.error(f'lambda_dot {lambda_dot} out of [0, {self.core.lambda_dot_d}]: f_SM reset to 0',
                       throttle_duration_sec=1.0)
        self.core.reset(0.0)
        return 0.0

    def stop_step(self):
        """One sample of the graceful stop: lambda_dot falls by at most max_deceleration * Ts."""
        lambda_dot = stop_step(self.core.lambda_dot, self.max_deceleration(), self.core.sample_time)
        self.core.reset(min(lambda_dot / self.core.lambda_dot_d, 1.0))

    # competing publishers ----------------------------------------------------------------------
    def set_publishers(self, counts, topic_names):
        """``{input: publisher count}`` from the graph; more than one: reported, the path speed ramps to 0."""
        before = self.competing_sources()
        self.input_publishers = dict(counts)
        competing = self.competing_sources()
        if competing and competing != before:
            self.log.error(f'multiple publishers on {competing} ({counts[competing]}, {topic_names[competing]}): '
                           f'path speed ramps to 0 at {self.max_deceleration():.4g} 1/s^2 until one is left',
                           throttle_duration_sec=1.0)

    def competing_sources(self):
        return competing_source(self.input_publishers)

    def stop_for_competing_sources(self, competing, f_sm_before):
        """Two sources on an input: which one sent this pair is unknown, so its content drives nothing;
        the path speed follows the graceful stop from where it was (``stop_step``). Returns lambda_dot."""
        self.core.reset(f_sm_before)
        self.stop_step()
        self.monitor.reject(competing, validation.Rejection(
            'multiple_publishers', f'{self.input_publishers[competing]} publishers: path speed ramps to 0'))
        return self.checked(self.core.lambda_dot)

    # stale inputs ------------------------------------------------------------------------------
    @property
    def stale(self):
        return self.watch.stale

    def check_stale(self):
        """Mark the inputs stale after the timeout (steady clock); True if they are."""
        if self.out.holding():
            return False  # the start handshake holds the first answer and has said what it waits for
        for outcome in self.pairer.expire(self.now_ns(), replay=self.replay_refused):
            self.on_outcome(outcome)  # the refused halves, offered again after a gap (their rejections are counted)
        if self.watch.check(self.now_ns()):
            self.became_stale()
        return self.watch.stale

    def became_stale(self):
        """The inputs became stale just now."""

    # diagnostics -------------------------------------------------------------------------------
    def on_diagnostics_timer(self):
        if self.now_ns() >= self.diagnostics_due_ns - self.diagnostics_period_ns // 2:
            self.publish_diagnostics()

    def check_period(self, stamp_ns):
        """The median input period against sample_time: one log line and a WARN in /diagnostics when off."""
        if not self.period_check.add(stamp_ns):
            return
        self.log.warning(f'inputs arrive every {self.period_check.median_ns / 1e9:.6g} s (median of the pair stamps) '
                         f'but sample_time is {self.core.sample_time} s: check sample_time')
        self.publish_diagnostics()

    def status(self):
        """(level, message) for /diagnostics."""
        competing = self.competing_sources()
        if competing:
            return ERROR, f'multiple publishers on {competing}'
        if self.stale:
            return ERROR, 'stale input'
        if self.pairs == 0:
            return WARN, 'waiting for joint speeds'
        if self.override.paused:
            return WARN, 'paused'
        if self.period_check.mismatch:
            return WARN, 'sample_time mismatch'
        if self.core.lambda_dot <= 1e-6 * self.core.lambda_dot_d:
            return WARN, 'stopped'
        if self.sliding_pairs:
            return OK, 'limit-constrained'
        return OK, 'free-running'

    def publish_diagnostics(self):
        now = self.now_ns()
        self.diagnostics_due_ns = now + self.diagnostics_period_ns
        level, message = self.status()
        sliding = self.sliding_pairs / self.window_pairs if self.window_pairs else 0.0
        age = self.watch.freshness.age_ns(now)
        median = self.period_check.median_ns
        values = [('f_sm', self.core.f_sm), ('u', self.core.u), ('lambda_dot', self.core.lambda_dot),
                  ('lambda_dot_d', self.core.lambda_dot_d), ('pairs', self.pairs),
                  ('sliding_fraction', round(sliding, 4)), ('stale', self.stale),
                  ('stale_events', self.watch.stale_events), ('order_restarts', self.pairer.order_restarts),
                  ('stamp_jumps_discarded', self.pairer.jumps_discarded),
                  ('stamp_jumps_followed', self.pairer.jumps_followed),
                  ('over_budget', 0 if self.budget is None else self.budget.dropped),
                  ('publishers', ' '.join(f'{t}={n}' for t, n in self.input_publishers.items())),
                  ('input_age_s', 'none' if age is None else f'{age / 1e9:.4f}'),
                  ('input_period_s', 'none' if median is None else f'{median / 1e9:.6g}'),
                  ('sample_time_s', self.core.sample_time)] + self.override.key_values()
        self.out.diagnostics(level, message, values + self.monitor.key_values())
        self.sliding_pairs = self.window_pairs = 0

    # lifecycle ---------------------------------------------------------------------------------
    def timers(self):
        """``[(period s, callback)]``: the steady-clock timers the mode needs beside diagnostics and the counts."""
        return []

    def attach(self, timers):
        """Create the mode's timers: ``timers.create(period s, callback)`` -> a timer (cancel/reset/is_canceled),
        ``timers.destroy(timer)``."""
        for period, callback in self.timers():
            timers.create(period, callback)

    def describe(self):
        """The mode's part of the start-up line."""
        raise NotImplementedError

    def close(self):
        """Shutdown (the node's ``close``)."""
