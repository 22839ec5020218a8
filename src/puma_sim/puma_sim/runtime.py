"""The simulator node's behaviour in each mode (no rclpy): what a command, a barrier check or a tick does.

``node.py`` declares the parameters, creates the publishers, subscription and timers and hands every
event to one of these classes (``runtime_class`` chooses it from ``mode``); they answer through the
node's outputs (``clock``, ``state``, ``pose``, ``markers``, ``diagnostics``, ``missing_subscribers``,
``holding``, ``flush``).

* :class:`Lockstep`: once the start barrier holds (and ``start_settle_time``), sample 0; then each
  command stamped with the current sample's time advances the plant one sample. No command for
  ``lockstep_stale_timeout`` is reported; the plant does not move meanwhile.
* :class:`Realtime`: the time master; :meth:`Realtime.run` ticks on absolute steady-clock deadlines
  k*Ts, integrating the latest command (zero once older than ``command_timeout``).
"""

import json
import time

import numpy as np

from puma_description import kinematics
from sm_runtime import validation
from sm_runtime.liveness import seconds_to_ns

from .plant import KinematicPlant
from .realtime import RealtimeStats, TickSchedule, set_timer_slack_ns

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
#: End-effector positions kept for the path marker (at 20-sample decimation and 1 ms: the last 10 s, longer than
#: a paper run). The marker is built and sent on the simulator's loop: 2,000 points cost ~4 ms every 20th sample.
MARKER_PATH_POINTS = 500
#: Real-time loop: stop spinning this long before a deadline and sleep to it (spin_once(timeout) returns
#: ~70-90 us late), then one spin_once(0) takes a command that arrived meanwhile.
SPIN_MARGIN_NS = 150_000


def initial_positions(p):
    """q(0), rad: ``initial_joint_positions``, or ``initial_pose`` solved by inverse kinematics if that is [0.0]."""
    q0 = np.array(p['initial_joint_positions'], dtype=float)
    if q0.size == 1:
        q0 = kinematics.ikine(np.array(p['initial_pose'], dtype=float), p['ik_config'])
    return q0


class Simulation:
    """What both modes share: the plant, commands checked, the outputs of a sample, the stale report.

    :param p: the node's parameters ``{name: value}`` (checked by its spec)
    :param out: the node (publishers behind ``state``, ``pose``, ``markers``, ...)
    :param log: a logger with ``info``/``warning(text, throttle_duration_sec=...)``
    :param now_ns: () -> the steady clock, ns
    """
    start_hold = False  # the first outputs wait for the start handshake (lock-step)
    owns_clock = False  # publishes /clock (lock-step)
    allow_repeat = False

    def __init__(self, p, out, log, now_ns):
        self.out, self.log, self.now_ns = out, log, now_ns
        self.joint_names = list(p['joint_names'])
        self.plant = KinematicPlant(initial_positions(p), p['sample_time'])
        self.sample_ns = seconds_to_ns(p['sample_time'])
        self.marker_decimation = p['marker_decimation']
        self.ee_path = []  # end-effector positions at the marker samples, m
        self.monitor = validation.InputMonitor(log.warning)
        self.command_fresh = validation.Freshness(0)
        self.live = {}
        self.set_live({k: p[k] for k in ('command_timeout', 'command_limit', 'lockstep_stale_timeout')})
        self.last_command_stamp = None
        self.started = False
        self.stale = False
        self.stale_events = 0

    def set_live(self, values):
        """Apply the live parameters (start-up, and each accepted change)."""
        self.live = {k: float(v) for k, v in values.items()}
        self.command_fresh.timeout_ns = seconds_to_ns(self.live[self.timeout_key])

    def reject_malformed(self, error):
        self.monitor.reject('joint_speed_command', validation.Rejection('malformed', str(error)))

    def check_command(self, msg, expected_ns=None):
        """The command's Rejection, or None."""
        return validation.check_vector(msg.velocity, msg.name, msg.stamp_ns, expected_names=self.joint_names,
                                       bound=self.live['command_limit'], last_stamp_ns=self.last_command_stamp,
                                       allow_repeat=self.allow_repeat, expected_stamp_ns=expected_ns)

    def set_stale(self, stale):
        if stale == self.stale:
            return
        self.stale = stale
        if stale:
            self.stale_events += 1
            self.log.warning(f'joint_speed_command stale: {self.stale_reaction}', throttle_duration_sec=1.0)
        else:
            self.log.info('joint_speed_command is back', throttle_duration_sec=1.0)

    def publish_state(self, stamp_ns, pose=True):
        self.out.state(stamp_ns, self.plant.q, self.plant.q_dot)
        if self.marker_decimation and self.plant.step_count % self.marker_decimation == 0:
            self.ee_path.append(kinematics.fkine(self.plant.q)[:3, 3])
            del self.ee_path[:-MARKER_PATH_POINTS]
            self.out.markers(stamp_ns, kinematics.link_origins(self.plant.q), self.ee_path)
        if pose:
            self.out.pose(stamp_ns, kinematics.fkine(self.plant.q))

    def status(self):
        """(level, message) for /diagnostics."""
        if not self.started:
            return WARN, 'waiting for the start barrier'
        if self.out.holding():
            return WARN, 'holding sample 0: ' + (self.out.hold_reason() or 'peers')
        if self.stale:
            return ERROR, f'stale command: {self.stale_status}'
        if self.command_fresh.last_ns is None:
            return WARN, 'waiting for joint_speed_command'
        return OK, 'running'

    def publish_diagnostics(self):
        level, message = self.status()
        age = self.command_fresh.age_ns(self.now_ns())
        values = [('steps', self.plant.step_count), ('sim_time_s', self.plant.time), ('stale', self.stale),
                  ('stale_events', self.stale_events),
                  ('command_age_s', 'none' if age is None else f'{age / 1e9:.4f}')]
        self.out.diagnostics(level, message, values + self.extra_diagnostics() + self.monitor.key_values())

    def extra_diagnostics(self):
        return []

    def attach(self, timers):
        """Create the mode's steady-clock timers: ``timers.create(period s, callback)`` -> a timer with cancel()."""

    def run(self, spin_once, keep_going):
        """The node's own spin loop, if the mode has one (``node_tools.spin_own_schedule``)."""


class Lockstep(Simulation):
    """Lock-step: advance one sample per command stamped with the current sample's time; owns /clock."""
    start_hold = True
    owns_clock = True
    timeout_key = 'lockstep_stale_timeout'
    stale_reaction = 'plant holds (lock-step paused)'
    stale_status = 'plant holds'

    def __init__(self, p, out, log, now_ns, barrier=()):
        super().__init__(p, out, log, now_ns)
        self.barrier = list(barrier)
        self.settle_ns = seconds_to_ns(p['start_settle_time'])
        self.barrier_since = None
        self.barrier_logged = False
        self.barrier_timer = None

    def attach(self, timers):
        self.barrier_timer = timers.create(0.02, self.check_barrier)
        timers.create(min(0.1, self.live['lockstep_stale_timeout'] / 4.0), self.check_stale)

    def check_barrier(self):
        """Sample 0 once every start_barrier topic (beyond our own outputs) has its subscribers, settled."""
        missing = self.out.missing_subscribers()
        if missing:
            if not self.barrier_logged:
                self.barrier_logged = True
                self.log.info('start: holding sample 0 for start_barrier: ' + ', '.join(missing))
            self.barrier_since = None
            return
        if self.barrier_since is None:
            self.barrier_since = self.now_ns()
        if self.now_ns() - self.barrier_since < self.settle_ns:
            return
        self.barrier_timer.cancel()
        self.started = True
        self.publish_step()

    def publish_step(self):
        stamp_ns = self.plant.step_count * self.sample_ns  # integer, exact for any k
        self.out.clock(stamp_ns)
        self.publish_state(stamp_ns)

    def on_command(self, msg):
        """:param msg: joint_state_cdr.JointStateData"""
        if not self.started:
            return
        rejection = self.check_command(msg, expected_ns=self.plant.step_count * self.sample_ns)
        if rejection is not None:
            self.monitor.reject('joint_speed_command', rejection)
            return
        self.last_command_stamp = msg.stamp_ns
        self.command_fresh.touch(self.now_ns())
        self.set_stale(False)
        self.plant.step(np.asarray(msg.velocity, dtype=float))
        self.publish_step()

    def check_stale(self):
        if self.started and self.command_fresh.stale(self.now_ns()):
            self.set_stale(True)

    def describe(self):
        return (f'start_barrier={[f"{t}:{n}" for t, n in self.barrier] or "none"}, '
                f'start_settle_time={self.settle_ns / 1e9} s, lockstep_stale_timeout={self.live["lockstep_stale_timeout"]} s')

    def close(self):
        self.out.flush()  # what was sent reaches every reader (the recorder's included) first


class Realtime(Simulation):
    """Real time: the graph's time master, ticking on absolute steady-clock deadlines k*Ts."""
    allow_repeat = True
    timeout_key = 'command_timeout'
    stale_reaction = 'joints stopped (zero speed)'
    stale_status = 'joints stopped'

    def __init__(self, p, out, log, now_ns, barrier=(), monotonic_ns=time.monotonic_ns, sleep=time.sleep):
        super().__init__(p, out, log, now_ns)
        self.last_command = np.zeros(kinematics.N_JOINTS)
        self.pose_decimation = p['pose_decimation']
        self.rt = RealtimeStats()
        self.last_state_stamp = None
        self.started = True
        self.monotonic_ns, self.sleep = monotonic_ns, sleep

    def on_command(self, msg):
        """:param msg: joint_state_cdr.JointStateData"""
        stamp_ns = msg.stamp_ns
        rejection = self.check_command(msg)
        now = self.now_ns()
        if rejection is None and stamp_ns > now:
            rejection = validation.Rejection('stamp_unexpected', f'stamp {stamp_ns} ns is ahead of this '
                                                                 f"simulator's clock ({now} ns)")
        if rejection is not None:
            self.monitor.reject('joint_speed_command', rejection)
            return
        self.last_command_stamp = stamp_ns
        # A command is as old as the joint state it answers (its stamp, our steady clock), so one that waited
        # in a queue (a stalled process) is not taken as fresh.
        self.command_fresh.touch(stamp_ns)
        self.last_command = np.asarray(msg.velocity, dtype=float)
        if stamp_ns == self.last_state_stamp:
            self.rt.answered(now - stamp_ns)  # arrival minus the tick it answers

    def run(self, spin_once, keep_going):
        """Tick on absolute deadlines; between ticks, ``spin_once(timeout s)`` for commands until the deadline
        is near. The steady clock is the one of rclpy's STEADY_TIME (time.monotonic_ns)."""
        set_timer_slack_ns(1)  # nanosleep wakes up ~50 us late with the default slack
        schedule = TickSchedule(self.sample_ns, self.monotonic_ns())
        while keep_going():
            remaining = schedule.remaining(self.monotonic_ns())
            if remaining > SPIN_MARGIN_NS:
                spin_once((remaining - SPIN_MARGIN_NS) / 1e9)
                continue
            if remaining > 0:
                self.sleep(remaining / 1e9)
            # A command that arrived in the margin (public API: one spin_once(0), ~70-80 us p50 on the
            # 2-core machine, which the tick then comes late by; the deadlines stay on the k*Ts grid).
            spin_once(0)
            now = self.monotonic_ns()
            self.on_tick(now, schedule.tick(now))

    def on_tick(self, now, steps=1):
        # Before the first command, and once the last one is older than command_timeout: stand still.
        fresh = self.command_fresh.last_ns is not None and not self.command_fresh.stale(now)
        self.set_stale(self.command_fresh.last_ns is not None and not fresh)
        on_time = self.last_state_stamp is not None and self.last_command_stamp == self.last_state_stamp
        self.rt.tick(now, on_time, steps - 1, self.command_fresh.last_ns is not None)
        command = self.last_command if fresh else np.zeros(kinematics.N_JOINTS)
        for _ in range(steps):  # a skipped sample: the held command acts for it too
            self.plant.step(command)
        self.last_state_stamp = now
        self.publish_state(now, pose=self.rt.ticks % self.pose_decimation == 0)

    def extra_diagnostics(self):
        return [(f'realtime_{k}', v) for k, v in self.rt.summary().items()]

    def describe(self):
        return f'command_timeout={self.live["command_timeout"]} s, pose_decimation={self.pose_decimation}'

    def close(self):
        print('REALTIME_STATS ' + json.dumps(self.rt.summary()), flush=True)


def runtime_class(mode):
    return Lockstep if mode == 'lockstep' else Realtime
