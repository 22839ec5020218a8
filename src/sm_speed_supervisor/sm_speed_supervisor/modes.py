"""The supervisor node's behaviour in each mode (no rclpy): what a pair, a timer tick or a graph count does.

``node.py`` declares the parameters, creates the publishers, subscriptions and timers and hands
every event to one of these classes (``runtime_class`` chooses it from ``mode`` and
``realtime_trigger``); they answer through a ``supervision.Outputs`` the node implements.

* :class:`Lockstep`: one answer per pair, nothing published while the loop is paused; a pause
  longer than ``lockstep_stale_timeout`` is reported, f_SM kept (sim time did not move either).
* :class:`RealtimeEvent`: one answer per pair as soon as it is complete; no pair for
  ``stale_timeout`` -> the stop ramp at ``max_deceleration`` on a timer at sample_time.
* :class:`RealtimeTimer`: a timer at sample_time updates f_SM with the newest pair once per tick.

Both real-time classes hold the path speed at 0 for a new consumer (``ConsumerHold``), ramp it to 0
on shutdown, and read inputs within ``pairing.INPUT_BUDGET``. Every mode ramps the path speed to 0
while an input has more than one publisher (docs/safety.md).
"""

import time

from sm_runtime.liveness import ConsumerHold, seconds_to_ns, stop_ramp
from .pairing import PAIR_TOPIC
from .supervision import ConsumerCount, Supervision

#: Shutdown: the ramp to 0 takes at most this long, s (a smaller max_deceleration is raised to fit).
SHUTDOWN_RAMP_S = 1.0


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
        self.publish_path_speed(self.checked(self.core.lambda_dot), new_sample=True)


def runtime_class(mode, realtime_trigger):
    """The class of ``mode`` (and, real time, ``realtime_trigger``)."""
    if mode == 'lockstep':
        return Lockstep
    return RealtimeEvent if realtime_trigger == 'event' else RealtimeTimer
