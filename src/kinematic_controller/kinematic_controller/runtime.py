"""The controller node's behaviour in each mode (no rclpy): what a joint state, a path speed or a tick does.

``node.py`` declares the parameters, creates the publishers, subscriptions and timers and hands
every event to one of these classes (``runtime_class`` chooses it from ``mode`` and
``realtime_trigger``); they answer through the node's outputs (``speeds``, ``zero_command``,
``markers``, ``state``, ``diagnostics``, ``holding``, ``finish``).

* :class:`Lockstep`: sample k is computed when joint_states k and (from the topic) the k-th path speed
  are here (``LockstepSchedule``); a wait longer than ``lockstep_stale_timeout`` is reported, nothing moves.
* :class:`RealtimeTimer`: a timer at sample_time steps with the newest joint state and path speed.
* :class:`RealtimeEvent`: each joint_states is answered at once; a watchdog sends the zero command once
  joint_states is stale.

Real time, stale joint_states -> zero joint speed command (lambda held); a stale path speed (arrival,
or the answers' lag) -> lambda_dot ramps to 0 at ``max_deceleration`` (``PathSpeedRamp``).
"""

import numpy as np

from puma_description import kinematics
from sm_runtime.validation import check_scalar
from sm_runtime import validation
from sm_runtime.liveness import seconds_to_ns

from .control import AccelerationLimitedSaturation, KinematicController, Saturation
from .lockstep import LockstepSchedule
from .path import HelixPath
from .path_speed_input import DEFAULT_STOP_SAMPLES, AnswerTracker, PathSpeedRamp

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
#: Layout of controller_state's position vector.
STATE_NAMES = (['lambda', 'lambda_dot', 'f_dir', 'abs_det']
               + [f'{c}_ref' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')]
               + [f'e_{c}' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')])


def build_controller(p):
    """The path and the controller core (with its saturation stage) from the node's parameters ``p``."""
    q_dot_max = np.array(p['joint_speed_max'], dtype=float)
    q_dot_min = None if list(p['joint_speed_min']) == [0.0] else p['joint_speed_min']
    if list(p['joint_acceleration_max']) == [0.0]:
        saturation = Saturation(p['saturation'], q_dot_max, q_dot_min)
    else:
        saturation = AccelerationLimitedSaturation(q_dot_max, p['joint_acceleration_max'], p['sample_time'],
                                                   q_dot_min, directional=p['saturation'] == 'directional')
    path = HelixPath(p['path_start'], p['path_orientation'], lambda_end=p['lambda_end'])
    return path, KinematicController(path, kinematics, saturation, p['sample_time'], gain=p['gain'], eps=p['eps'])


class Control:
    """What every mode shares: inputs checked, one controller step, the outputs, the stale report, diagnostics.

    :param p: the node's parameters ``{name: value}`` (checked by its spec)
    :param out: the node (publishers behind ``speeds``, ``zero_command``, ``markers``, ``state``, ...)
    :param log: a logger with ``info``/``warning(text, throttle_duration_sec=...)``
    :param now_ns: () -> the steady clock, ns
    """
    newest_state_only = False   # joint_states keeps only the newest message (real time, event)
    path_speed_stamped = False  # the path speed comes from path_speed_stamped
    start_hold = False          # the first sample's outputs wait for the start handshake (lock-step)

    def __init__(self, p, out, log, now_ns):
        self.out, self.log, self.now_ns = out, log, now_ns
        self.path, self.core = build_controller(p)
        self.use_topic = p['path_speed_source'] == 'topic'
        self.constant_speed = p['constant_path_speed']
        self.joint_names = list(p['joint_names'])
        self.marker_decimation = p['marker_decimation']
        self.state_decimation = 1
        self.sample_ns = seconds_to_ns(p['sample_time'])
        self.monitor = validation.InputMonitor(log.warning)
        self.state_fresh = validation.Freshness(0)
        self.speed_fresh = validation.Freshness(0)
        self.progress = validation.Freshness(0)  # lockstep: last sample computed
        self.live = {}
        self.set_live({k: p[k] for k in ('position_limit', 'path_speed_limit', 'stale_timeout',
                                         'lockstep_stale_timeout')})
        self.last_state_stamp = None
        self.samples = 0
        self.done = False
        self.stale = ''                  # '' or the stale input's name
        self.stale_events = 0
        self.zero_commands = 0
        self.dropped_states = 0          # realtime event: ticks whose joint_states was not answered (stamp gaps)

    def set_live(self, values):
        """Apply the live parameters (start-up, and each accepted change)."""
        self.live = {k: float(v) for k, v in values.items()}
        self.state_fresh.timeout_ns = self.speed_fresh.timeout_ns = seconds_to_ns(self.live['stale_timeout'])
        self.progress.timeout_ns = seconds_to_ns(self.live['lockstep_stale_timeout'])

    # inputs ------------------------------------------------------------------------------------
    def reject_malformed(self, topic, error):
        """Bytes the codec refuses: counted and logged like any rejection."""
        self.monitor.reject(topic, validation.Rejection('malformed', str(error)))

    def on_joint_states(self, msg):
        """:param msg: joint_state_cdr.JointStateData"""
        stamp_ns = msg.stamp_ns
        rejection = validation.check_vector(msg.position, msg.name, stamp_ns, field='position',
                                            expected_names=self.joint_names, bound=self.live['position_limit'],
                                            last_stamp_ns=self.last_state_stamp)
        if rejection is not None:
            self.monitor.reject('joint_states', rejection)
            return
        self.count_dropped(stamp_ns)
        self.last_state_stamp = stamp_ns
        self.state_fresh.touch(self.now_ns())
        self.on_state(stamp_ns, np.asarray(msg.position, dtype=float))

    def count_dropped(self, stamp_ns):
        """A joint state arrived stamped ``stamp_ns`` (after the last one)."""

    def on_path_speed(self, value):
        """:param value: lambda_dot, 1/s (path_speed)"""
        rejection = check_scalar(value, name='lambda_dot', low=0.0, high=self.live['path_speed_limit'])
        if rejection is not None:
            self.monitor.reject('path_speed', rejection)
            value = 0.0  # keep the sample count aligned, hold the path
        self.speed_fresh.touch(self.now_ns())
        self.on_speed(value)

    # one sample --------------------------------------------------------------------------------
    def step(self, stamp_ns, q, lambda_dot):
        if self.core.finished:
            self.finish()
            return
        out = self.core.step(q, lambda_dot)
        self.samples += 1
        self.progress.touch(self.now_ns())
        self.out.speeds(stamp_ns, out.q_dot_d, out.q_dot_ds)  # q_dot_ds first: the simulator waits for it only
        self.sent(stamp_ns)
        if self.marker_decimation and (self.samples - 1) % self.marker_decimation == 0:
            self.out.markers(stamp_ns, out.p_ref[:3])
        if (self.samples - 1) % self.state_decimation:
            return
        self.out.state(stamp_ns, np.concatenate([[out.lam, out.lambda_dot, out.f_dir, out.abs_det], out.p_ref,
                                                 out.error]))

    def sent(self, stamp_ns):
        """The pair stamped ``stamp_ns`` went out."""

    def released(self):
        """The start handshake sent a held message: the lock-step stale watch counts from then."""
        self.progress.touch(self.now_ns())

    def finish(self):
        self.log.info(f'lambda reached {self.core.lam:.6f} after {self.samples} samples: done')
        self.out.finish()  # every reader (the recorder's included) has the last sample before the node goes
        self.done = True

    # stale inputs ------------------------------------------------------------------------------
    def set_stale(self, what):
        """Record the stale input ('' when none); log the transitions."""
        if what == self.stale:
            return
        if what:
            self.stale_events += 1
            self.log.warning(f'{what} stale: {self.stale_reaction(what)}', throttle_duration_sec=1.0)
        else:
            self.log.info(f'{self.stale} is back', throttle_duration_sec=1.0)
        self.stale = what

    # diagnostics -------------------------------------------------------------------------------
    def publish_diagnostics(self):
        if self.done:
            level, message = OK, 'done'
        elif self.stale:
            level, message = ERROR, f'stale {self.stale}'
        elif self.samples == 0:
            level, message = WARN, 'waiting for joint_states'
        else:
            level, message = OK, 'running'
        now = self.now_ns()

        def age(fresh):
            a = fresh.age_ns(now)
            return 'none' if a is None else f'{a / 1e9:.4f}'
        values = [('samples', self.samples), ('lambda', self.core.lam), ('stale', self.stale or 'none'),
                  ('stale_events', self.stale_events), ('zero_commands', self.zero_commands),
                  ('dropped_joint_states', self.dropped_states),
                  ('joint_states_age_s', age(self.state_fresh)), ('path_speed_age_s', age(self.speed_fresh))]
        self.out.diagnostics(level, message, values + self.path_speed_diagnostics() + self.monitor.key_values())

    def path_speed_diagnostics(self):
        return []

    def timers(self):
        """``[(period s, callback)]``: the mode's steady-clock timers beside diagnostics."""
        return []


class Lockstep(Control):
    """Lock-step: sample k when its joint state and (from the topic) its path speed are here."""
    start_hold = True

    def __init__(self, p, out, log, now_ns):
        super().__init__(p, out, log, now_ns)
        self.schedule = LockstepSchedule(self.use_topic, self.constant_speed)

    def on_state(self, stamp_ns, q):
        self.schedule.add_state(stamp_ns, q)
        self.try_step()

    def on_speed(self, value):
        self.schedule.add_speed(value)
        self.try_step()

    def try_step(self):
        if self.done:
            return
        sample = self.schedule.next_sample(first=self.samples == 0)
        if sample is not None:
            self.step(*sample)

    def stale_reaction(self, what):
        return 'lock-step loop paused (nothing moves until it arrives)'

    def check_stale(self):
        if self.done or self.samples == 0 or self.out.holding():
            return  # not started, or the start handshake holds sample 0 (it said what it waits for)
        self.set_stale(self.schedule.waiting_for() if self.progress.stale(self.now_ns()) else '')

    def timers(self):
        return [(min(0.1, self.live['lockstep_stale_timeout'] / 4.0), self.check_stale)]

    def describe(self):
        return 'lockstep', self.live['lockstep_stale_timeout'], ''


class Realtime(Control):
    """Real time: each sample uses the newest joint state and the latest path speed (ramped down if it falls)."""

    def __init__(self, p, out, log, now_ns):
        super().__init__(p, out, log, now_ns)
        self.trigger = p['realtime_trigger']
        self.max_deceleration = p['max_deceleration']
        self.state_decimation = p['state_decimation']
        self.ramp = PathSpeedRamp(p['sample_time'], p['max_deceleration'])
        self.path_speed_stamped = self.use_topic and p['path_speed_stamped']
        self.answers = AnswerTracker() if self.path_speed_stamped else None  # which sample each answer is for
        self.latest_state = None
        self.latest_speed = 0.0

    def on_state(self, stamp_ns, q):
        self.latest_state = (stamp_ns, q)

    def on_speed(self, value):
        self.latest_speed = value

    def on_path_speed_stamped(self, msg):
        """An answer stamped with the pair it is for; an older one than the newest is not used.

        :param msg: joint_state_cdr.JointStateData
        """
        limit = self.live['path_speed_limit']
        rejection = validation.check_vector(msg.velocity, msg.name, msg.stamp_ns, expected_names=['lambda'],
                                            bound=limit)
        if rejection is None:
            rejection = check_scalar(msg.velocity[0], name='lambda_dot', low=0.0, high=limit)
        if rejection is not None:
            self.monitor.reject('path_speed_stamped', rejection)
            return
        if self.answers.answer(msg.stamp_ns):
            self.latest_speed = float(msg.velocity[0])
            self.speed_fresh.touch(self.now_ns())

    def sent(self, stamp_ns):
        if self.answers is not None:
            self.answers.sent(stamp_ns)

    def stale_reaction(self, what):
        return 'zero joint speed command, lambda held' if what == 'joint_states' else 'lambda_dot ramps to 0'

    def on_tick(self):
        if self.latest_state is None or self.done:
            return
        now = self.now_ns()
        if self.state_fresh.stale(now):
            self.set_stale('joint_states')
            self.last_state_stamp = None  # stamp order starts afresh (a restarted simulator)
            if self.answers is not None:
                self.answers.restart()
            self.zero_commands += 1
            self.out.zero_command(now, np.zeros(kinematics.N_JOINTS))
            return
        self.step(self.latest_state[0], self.latest_state[1], self.path_speed(now))

    def path_speed(self, now):
        """The lambda_dot for this sample: the newest answer, or the ramp towards it or 0 (stale)."""
        if not self.use_topic:
            self.set_stale('')
            return self.constant_speed
        stale = self.speed_fresh.stale(now)
        if self.answers is not None:
            self.answers.check()
            lag = self.answers.lag_ns()
            stale = stale or (lag is not None and lag > self.speed_fresh.timeout_ns)
        self.set_stale('path_speed' if stale else '')
        return self.ramp.next(0.0 if stale else self.latest_speed)

    def path_speed_diagnostics(self):
        """The answers' counts (path_speed_stamped) and the samples the deceleration bound acted on."""
        if not self.use_topic:
            return []
        values = [('path_speed_ramped', self.ramp.ramps)]
        if self.answers is not None:
            a = self.answers
            lag = a.lag_ns()
            values += [('path_speed_answered', a.answered), ('path_speed_late', a.late),
                       ('path_speed_missing', a.missing), ('path_speed_unknown', a.unknown),
                       ('path_speed_lag_s', 'none' if lag is None else f'{lag / 1e9:.4f}')]
        return values

    def describe(self):
        stop = self.max_deceleration or f'0 (a stop in {DEFAULT_STOP_SAMPLES} samples)'
        return f'realtime (trigger {self.trigger})', self.live['stale_timeout'], f'max_deceleration={stop} 1/s^2, '


class RealtimeTimer(Realtime):
    """Real time, ``realtime_trigger: timer``: an own timer at sample_time."""

    def __init__(self, p, out, log, now_ns):
        super().__init__(p, out, log, now_ns)
        self.sample_time = p['sample_time']

    def timers(self):
        return [(self.sample_time, self.on_tick)]


class RealtimeEvent(Realtime):
    """Real time, ``realtime_trigger: event``: each joint_states answered at once (the simulator is the time
    master); only the newest joint state matters (older ones are past their deadline)."""
    newest_state_only = True

    def on_state(self, stamp_ns, q):
        super().on_state(stamp_ns, q)
        self.on_tick()

    def count_dropped(self, stamp_ns):
        # The simulator stamps its ticks k*Ts apart: a gap of n periods means n - 1 went unanswered (replaced in
        # the depth-1 queue by a newer one, or skipped by the simulator itself).
        if self.last_state_stamp is not None:
            self.dropped_states += max(0, round((stamp_ns - self.last_state_stamp) / self.sample_ns) - 1)

    def on_watchdog(self):
        """Stale joint_states: the zero command (no joint state comes to trigger it)."""
        if self.latest_state is not None and self.state_fresh.stale(self.now_ns()):
            self.on_tick()

    def timers(self):
        return [(self.live['stale_timeout'] / 2.0, self.on_watchdog)]


def runtime_class(mode, realtime_trigger):
    """The class of ``mode`` (and, real time, ``realtime_trigger``)."""
    if mode == 'lockstep':
        return Lockstep
    return RealtimeEvent if realtime_trigger == 'event' else RealtimeTimer
