"""The supervisor node's behaviour in each mode (no rclpy): what a pair, a timer tick or a graph count does.

``node.py`` declares the parameters, creates the publishers, subscriptions and timers and hands
every event to one of these classes (``runtime_class`` chooses it from ``mode`` and
``realtime_trigger``); they answer through an :class:`Outputs` the node implements.

* :class:`Lockstep`: one answer per pair, nothing published while the loop is paused; a pause
  longer than ``lockstep_stale_timeout`` is reported, f_SM kept (sim time did not move either).
* :class:`RealtimeEvent`: one answer per pair as soon as it is complete; no pair for
  ``stale_timeout`` -> the stop ramp at ``max_deceleration`` on a timer at sample_time.
* :class:`RealtimeTimer`: a timer at sample_time updates f_SM with the newest pair once per tick.

Both real-time classes hold the path speed at 0 for a new consumer (``ConsumerHold``), ramp it to 0
on shutdown, and read inputs within ``pairing.INPUT_BUDGET``. Every mode ramps the path speed to 0
while an input has more than one publisher (docs/safety.md).
"""

import dataclasses
import math
import time

import numpy as np

from . import validation
from .liveness import (ConsumerHold, InputWatch, PeriodCheck, resolve_max_deceleration, resolve_stale_timeout,
                       seconds_to_ns, stop_ramp, stop_step)
from .pairing import INPUT_BUDGET, INPUTS, PAIR_TOPIC, Half, InputBudget, StampPairer, time_base
from .supervisor import SlidingModeSupervisor

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
#: Shutdown: the ramp to 0 takes at most this long, s (a smaller max_deceleration is raised to fit).
SHUTDOWN_RAMP_S = 1.0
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
                                                   'stamp_window')}
        self.live['stale_timeout'] = resolve_stale_timeout(values['stale_timeout'], self.core.sample_time)

    def stale_timeout_ns(self):
        return seconds_to_ns(self.live['stale_timeout'])

    def stamp_window_ns(self):
        return None

    def max_deceleration(self):
        return resolve_max_deceleration(self.live['max_deceleration'], self.core.lambda_dot_d, self.core.sample_time)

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
            self.publish_path_speed(lambda_dot)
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

    def publish_path_speed(self, lambda_dot):
        self.out.path_speed(lambda_dot, self.answer_stamp_ns, self.stamped_first)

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

    replay_refused = False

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
                  ('sample_time_s', self.core.sample_time)]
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


class Lockstep(Supervision):
    """Lock-step: answer each pair; a pause of the loop is only reported (nothing moves, f_SM kept)."""
    start_hold = True
    replay_refused = True  # the controller waits for its pair's answer

    def stale_timeout_ns(self):
        return seconds_to_ns(self.live['lockstep_stale_timeout'])

    def inputs_back(self):  # sim time did not move while the loop was paused: continue where it stopped
        self.log.info('inputs are back: the lock-step loop continues', throttle_duration_sec=1.0)

    def became_stale(self):
        self.log.warning(f'no pair for {self.live["lockstep_stale_timeout"]} s: lock-step loop paused (nothing moves '
                         'until the next pair)', throttle_duration_sec=1.0)

    def timers(self):
        return [(min(0.1, self.live['lockstep_stale_timeout'] / 4.0), self.check_stale)]

    def describe(self):
        return f'lockstep (answers each pair), stale_timeout={self.live["lockstep_stale_timeout"]} s'

    def close(self):
        self.out.flush(lockstep=True)


class Realtime(Supervision):
    """Real time: stale inputs and shutdown ramp the path speed to 0; a new consumer holds it at 0 a while."""
    stamped_first = True  # the controller's choice in real time
    budgeted = True

    def __init__(self, values, out, log, now_ns, sleep=time.sleep, monotonic_ns=time.monotonic_ns):
        super().__init__(values, out, log, now_ns)
        self.state_decimation = values['state_decimation']
        self.consumer = ConsumerHold(seconds_to_ns(values['consumer_settle_time']))
        self.consumer_count = ConsumerCount()
        self.trigger = values['realtime_trigger']
        self.sleep, self.monotonic_ns = sleep, monotonic_ns

    def stamp_window_ns(self):
        window = self.live['stamp_window']
        return seconds_to_ns(window) if window > 0.0 else None

    def on_pair(self, stamp_ns, desired, saturated):
        self.check_period(stamp_ns)  # (lock-step stamps are the simulator's k * Ts, set by the same sample_time)
        self.process_pair(stamp_ns, desired, saturated)

    def inputs_back(self):  # eq. (22) continues from where the stop ramp is
        self.log.info(f'inputs are back: f_SM continues from {self.core.f_sm:.4g}', throttle_duration_sec=1.0)

    def became_stale(self):
        # Start the stamp order afresh: a restarted controller, or one bogus future stamp, must not lock the
        # inputs out for longer than the timeout.
        for rejection in self.pairer.restart():
            self.monitor.reject(PAIR_TOPIC, rejection)
        self.log.warning(f'inputs stale for {self.live["stale_timeout"]} s: path speed ramps to 0 at '
                         f'{self.max_deceleration():.4g} 1/s^2', throttle_duration_sec=1.0)

    def consumer_hold(self):
        now = self.now_ns()
        consumers = self.consumer_count.count(now, self.out.subscribers(), self.consumer.consumers,
                                              self.out.consumer_endpoints)
        new, held = self.consumer.update(now, consumers)
        if new:
            self.log.info(f'new path_speed consumer: path speed 0 for {self.consumer.settle_ns / 1e9} s, then f_SM '
                          'ramps from 0', throttle_duration_sec=1.0)
        if held:
            self.core.reset(0.0)
        return held

    def describe(self):
        return (f'realtime (trigger {self.trigger}), stale_timeout={self.live["stale_timeout"]} s, '
                f'max_deceleration={self.max_deceleration():.6g} 1/s^2')

    def shutdown_ramp(self):
        """The path speed values of the shutdown ramp to 0, one per sample (at most SHUTDOWN_RAMP_S long)."""
        deceleration = max(self.max_deceleration(), self.core.lambda_dot / SHUTDOWN_RAMP_S)
        return stop_ramp(self.core.lambda_dot, deceleration, self.core.sample_time)

    def close(self):
        """The path speed ramps to 0 before the node goes, one value per sample_time (steady clock)."""
        if self.core.lambda_dot == 0.0:
            return
        next_ns = self.monotonic_ns()
        for value in self.shutdown_ramp():
            next_ns += seconds_to_ns(self.core.sample_time)
            self.sleep(max(0.0, (next_ns - self.monotonic_ns()) / 1e9))
            self.core.reset(min(value / self.core.lambda_dot_d, 1.0))
            self.publish_path_speed(value)
        self.out.flush(lockstep=False)
        self.log.info('shutdown: path speed ramped to 0')


class RealtimeEvent(Realtime):
    """Real time, ``realtime_trigger: event``: each pair answered at once; a watchdog starts the stop ramp.

    The watchdog runs at stale_timeout / 2; the stop ramp is a timer at sample_time that runs only while
    the inputs are stale and the path speed is above 0 (``stop_timer``, set by :meth:`attach`).
    """

    stop_timer = timers_api = watchdog = None

    def attach(self, timers):
        self.timers_api = timers
        self.watchdog = timers.create(self.live['stale_timeout'] / 2.0, self.on_watchdog)
        self.stop_timer = timers.create(self.core.sample_time, self.on_stop_tick)
        self.stop_timer.cancel()

    def set_live(self, values):
        super().set_live(values)
        if self.watchdog is not None and self.watchdog.timer_period_ns != self.stale_timeout_ns() // 2:
            # A new timer: a changed period would only apply after the pending (old, maybe long) one.
            self.timers_api.destroy(self.watchdog)
            self.watchdog = self.timers_api.create(self.live['stale_timeout'] / 2.0, self.on_watchdog)

    def inputs_back(self):
        self.stop_timer.cancel()
        super().inputs_back()

    def became_stale(self):
        self.stop_timer.reset()  # the stop ramp, one step per sample_time
        super().became_stale()

    def on_stop_tick(self):
        """Stale inputs: the stop ramp at sample_time; ends (cancelled) once at 0."""
        if not self.stale:
            self.stop_timer.cancel()
            return
        self.stop_step()
        self.publish_path_speed(self.checked(self.core.lambda_dot))
        if self.core.lambda_dot == 0.0:
            self.stop_timer.cancel()

    def on_watchdog(self):
        if self.check_stale():
            if self.stop_timer.is_canceled() and self.core.lambda_dot == 0.0:
                self.publish_path_speed(0.0)  # stopped: path speed 0 while there is nothing fresh
        elif self.pairs == 0:
            self.no_pair_yet()

    def no_pair_yet(self):
        """Nothing has come yet: the path waits at 0 (what a tick without a pair sends)."""
        if self.competing_sources():
            self.stop_step()
        else:
            self.core.reset(0.0)
        self.consumer_hold()
        self.publish_path_speed(self.checked(self.core.lambda_dot))


class RealtimeTimer(Realtime):
    """Real time, ``realtime_trigger: timer``: a timer at sample_time applies eq. (22) to the newest pair."""
    event_driven = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.latest_pair = None  # the newest complete pair, used by the next tick

    def on_pair(self, stamp_ns, desired, saturated):
        self.check_period(stamp_ns)
        # The tick applies eq. (22) once per sample to the latest pair: a burst of queued pairs (e.g. right
        # after a restart) must not advance f_SM by many samples at once.
        self.latest_pair = (stamp_ns, desired, saturated)
        self.watch.freshness.touch(self.now_ns())

    def became_stale(self):
        self.latest_pair = None
        super().became_stale()

    def timers(self):
        return [(self.core.sample_time, self.on_tick)]

    def on_tick(self):
        self.check_stale()
        pair, self.latest_pair = self.latest_pair, None
        if pair is not None:
            self.process_pair(*pair)
        if self.stale or (pair is None and self.competing_sources()):  # (a pair while competing: one stop step)
            self.stop_step()
        elif self.pairs == 0:
            self.core.reset(0.0)  # nothing has come yet: the path waits
        self.consumer_hold()
        self.publish_path_speed(self.checked(self.core.lambda_dot))


def runtime_class(mode, realtime_trigger):
    """The class of ``mode`` (and, real time, ``realtime_trigger``)."""
    if mode == 'lockstep':
        return Lockstep
    return RealtimeEvent if realtime_trigger == 'event' else RealtimeTimer
