"""``kinematic_controller`` node: Fig. 1's 2-DOF path-tracking controller plus saturation on ROS 2.

Lock-step: sample k is computed when ``joint_states`` stamped k*Ts has arrived and, with
``path_speed_source: topic``, the k-th ``path_speed`` message (the supervisor answers each
sample's joint-speed pair with the path speed of the next sample; sample 0 uses 0, i.e. f_SM(0) = 0).
Real time: each joint_states is answered at once with the latest path speed
(``realtime_trigger: event``, the simulator is the time master), or a wall-clock timer at
``sample_time`` uses the latest joint state and path speed (``timer``). The path speed comes from
``path_speed_stamped`` (``path_speed_stamped: true``): each answer carries the stamp of the pair it
answers, so late and missing answers are counted in /diagnostics; and the lambda_dot in use never
falls faster than ``max_deceleration`` (``path_speed_input.PathSpeedRamp``).
When lambda reaches its end the node logs it, flushes its publishers and exits with code 0.

Inputs go through ``sm_speed_supervisor.validation`` (joint names, 6 finite positions within
``position_limit``, increasing stamps; path speed finite in [0, ``path_speed_limit``]); rejections
are counted per topic and reason in /diagnostics. Real time: joint_states older than
``stale_timeout`` -> zero joint speed command (``joint_speed_saturated`` = 0, lambda held);
path_speed older than ``stale_timeout`` (arrival, or stamp behind the last pair sent) -> lambda_dot
ramps to 0 at ``max_deceleration`` (then lambda held, the position loop keeps the robot on the
path). Lock-step: a wait longer than ``lockstep_stale_timeout`` (steady clock) is reported stale;
nothing moves meanwhile (the simulator advances only on a command).
"""

import sys

import numpy as np
from rclpy.clock import Clock, ClockType
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from puma_description import kinematics
from sm_ros_common import checks, markers
from sm_speed_supervisor.start_gate import parse_barrier
from sm_speed_supervisor import ros_io, stream_io, validation

from .control import AccelerationLimitedSaturation, KinematicController, Saturation
from .lockstep import LockstepSchedule
from .parameters import SPEC, TOPICS
from .path_speed_input import DEFAULT_STOP_SAMPLES, AnswerTracker, PathSpeedRamp
from .path import HelixPath

#: Real time, event: joint_states keeps only the newest message (reliable, like the publisher's end).
NEWEST_ONLY_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST, depth=1)
#: Layout of controller_state's position vector.
STATE_NAMES = (['lambda', 'lambda_dot', 'f_dir', 'abs_det']
               + [f'{c}_ref' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')]
               + [f'e_{c}' for c in ('x', 'y', 'z', 'alpha', 'beta', 'gamma')])


#: Points of the reference path's line marker.
REFERENCE_LINE_POINTS = 400


def reference_line(path, points=REFERENCE_LINE_POINTS):
    """Positions ``f(lambda)[:3]`` (m) over ``[0, lambda_end]``: the whole reference path."""
    return np.array([path.f(lam)[:3] for lam in np.linspace(0.0, path.lambda_end, points)])


def reference_path_marker(line):
    """The reference path's LINE_STRIP (stamp 0): built once, its stamp set at each publish."""
    return markers.marker(0, 0, 'reference_path', Marker.LINE_STRIP, line, 0.004, (0.6, 0.6, 0.6, 0.8))


def reference_markers(stamp_ns, path_marker, point):
    """MarkerArray: the reference path (``path_marker``, now stamped ``stamp_ns``) and the reference point
    ``f(lambda)`` now (SPHERE_LIST)."""
    ros_io.set_stamp(path_marker.header.stamp, stamp_ns)
    return MarkerArray(markers=[
        path_marker,
        markers.marker(stamp_ns, 1, 'reference_point', Marker.SPHERE_LIST, [point], 0.02, (0.9, 0.1, 0.1, 1.0)),
    ])


class KinematicControllerNode(Node):
    def __init__(self, **kwargs):  # kwargs go to rclpy's Node (context, parameter_overrides, ...)
        super().__init__('kinematic_controller', **kwargs)
        p = ros_io.declare_parameters(self, SPEC)
        self.mode = p['mode']
        q_dot_max = np.array(p['joint_speed_max'], dtype=float)
        q_dot_min = None if list(p['joint_speed_min']) == [0.0] else p['joint_speed_min']
        if list(p['joint_acceleration_max']) == [0.0]:
            saturation = Saturation(p['saturation'], q_dot_max, q_dot_min)
        else:
            saturation = AccelerationLimitedSaturation(q_dot_max, p['joint_acceleration_max'], p['sample_time'],
                                                       q_dot_min, directional=p['saturation'] == 'directional')
        path = HelixPath(p['path_start'], p['path_orientation'], lambda_end=p['lambda_end'])
        self.core = KinematicController(path, kinematics, saturation, p['sample_time'], gain=p['gain'], eps=p['eps'])
        self.use_topic = p['path_speed_source'] == 'topic'
        self.constant_speed = p['constant_path_speed']
        self.joint_names = list(p['joint_names'])
        self.params = p
        self.live = {k: p[k] for k in SPEC.live}
        ros_io.watch_parameters(self, SPEC, self.set_live)

        self.desired_pub = self.create_publisher(JointState, 'joint_speed_desired', ros_io.writer_qos(self.mode))
        self.saturated_pub = self.create_publisher(JointState, 'joint_speed_saturated', ros_io.writer_qos(self.mode))
        self.state_pub = self.create_publisher(JointState, 'controller_state', ros_io.writer_qos(self.mode))
        self.marker_decimation = p['marker_decimation']
        self.marker_pub = self.create_publisher(MarkerArray, 'reference_markers', ros_io.writer_qos(self.mode))
        # 400 points: built once (~0.6 ms); rclpy converts the message when publish() is called, so the
        # marker can be re-stamped for the next one (the start hold keeps sample 0's only until sample 1).
        self.reference_path_marker = reference_path_marker(reference_line(path))
        serialized = p['serialized_io']
        self.speeds_out = stream_io.JointStateOutput(self.joint_names, serialized)  # q_dot_d and q_dot_ds
        self.state_out = stream_io.JointStateOutput(STATE_NAMES, serialized)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', ros_io.DIAGNOSTICS_QOS)
        # Real time, event: only the newest joint state matters (older ones are past their deadline), so the
        # queue holds one; a newer message replaces an unread one.
        self.event_driven = self.mode == 'realtime' and p['realtime_trigger'] == 'event'
        state_qos = NEWEST_ONLY_QOS if self.event_driven else ros_io.STREAM_QOS
        self.state_sub = stream_io.joint_state_subscription(self, 'joint_states', self.on_joint_states, state_qos,
                                                            serialized, on_error=self.on_malformed('joint_states'))
        self.sample_ns = ros_io.seconds_to_ns(p['sample_time'])
        self.speed_sub = None
        self.answers = None             # realtime, path_speed_stamped: which sample each answer is for
        self.ramp = PathSpeedRamp(p['sample_time'], p['max_deceleration'])  # realtime
        if self.use_topic and self.mode == 'realtime' and p['path_speed_stamped']:
            self.answers = AnswerTracker()
            self.speed_sub = stream_io.joint_state_subscription(
                self, 'path_speed_stamped', self.on_path_speed_stamped, ros_io.STREAM_QOS, serialized,
                on_error=self.on_malformed('path_speed_stamped'))
        elif self.use_topic:
            self.speed_sub = stream_io.float64_subscription(self, 'path_speed', self.on_path_speed, ros_io.STREAM_QOS,
                                                            serialized, on_error=self.on_malformed('path_speed'))
        # Lock-step: the first sample's outputs wait until their consumers subscribe (docs/startup.md): the
        # simulator (publishes joint_states) for q_dot_ds, the supervisor (publishes path_speed) for both.
        simulator = ('simulator', self.state_sub.topic_name)
        supervisor = [('supervisor', self.speed_sub.topic_name)] if self.use_topic else []
        self.start_hold = None if self.mode == 'realtime' else ros_io.start_hold(
            self, [(self.desired_pub, supervisor), (self.saturated_pub, [simulator] + supervisor),
                   (self.state_pub, []), (self.marker_pub, [])], barrier=parse_barrier(p['start_barrier']))
        self.schedule = LockstepSchedule(self.use_topic, self.constant_speed)  # lockstep
        self.latest_state = None        # realtime
        self.latest_speed = 0.0         # realtime / sample 0
        self.last_state_stamp = None
        self.samples = 0
        self.done = False
        self.monitor = validation.InputMonitor(self.get_logger().warning)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.state_fresh = validation.Freshness(0)
        self.speed_fresh = validation.Freshness(0)
        self.progress = validation.Freshness(0)  # lockstep: last sample computed
        self.set_timeouts()
        self.stale = ''                  # '' or the stale input's name
        self.stale_events = 0
        self.zero_commands = 0
        self.dropped_states = 0          # realtime event: ticks whose joint_states was not answered (stamp gaps)
        self.create_timer(p['diagnostics_period'], self.publish_diagnostics, clock=self.steady)
        self.state_decimation = p['state_decimation'] if self.mode == 'realtime' else 1
        if self.event_driven:  # a watchdog only: stale joint_states -> zero command
            self.create_timer(p['stale_timeout'] / 2.0, self.on_watchdog, clock=self.steady)
        elif self.mode == 'realtime':
            self.create_timer(p['sample_time'], self.on_tick, clock=self.steady)
        else:
            self.create_timer(min(0.1, p['lockstep_stale_timeout'] / 4.0), self.check_lockstep_stale,
                              clock=self.steady)
        minimum = '-joint_speed_max' if q_dot_min is None else list(q_dot_min)
        trigger = '' if self.mode == 'lockstep' else f' (trigger {p["realtime_trigger"]})'
        stale = p['stale_timeout'] if self.mode == 'realtime' else p['lockstep_stale_timeout']
        topics_in = [self.state_sub.topic_name] + ([self.speed_sub.topic_name] if self.use_topic else [])
        # Logged by ros_io.run_node once the parameters passed its checks (an error comes alone).
        self.startup_line = (
            f'start: {self.mode}{trigger}, Ts={p["sample_time"]} s, saturation {p["saturation"]}, '
            f'joint_acceleration_max={list(p["joint_acceleration_max"])} rad/s^2, '
            f'joint_speed_max={q_dot_max.tolist()} rad/s, joint_speed_min={minimum}, gain={p["gain"]} 1/s, '
            f'eps={p["eps"]}, lambda_end={p["lambda_end"]}, path {p["path_orientation"]} from {list(p["path_start"])}, '
            f'path speed from '
            f'{self.speed_sub.topic_name if self.use_topic else f"constant {self.constant_speed} 1/s"}, '
            f'position_limit={p["position_limit"]} rad, path_speed_limit={p["path_speed_limit"]} 1/s, '
            f'stale_timeout={stale} s, '
            + (f'max_deceleration={p["max_deceleration"] or f"0 (a stop in {DEFAULT_STOP_SAMPLES} samples)"} 1/s^2, '
               if self.mode == 'realtime' else '')
            + f'namespace {self.get_namespace()}, in {", ".join(topics_in)}, '
            f'out {self.desired_pub.topic_name}, {self.saturated_pub.topic_name}, {self.state_pub.topic_name}, {self.marker_pub.topic_name}')

    @property
    def rejected(self):
        return self.monitor.total

    def now_ns(self):
        return self.steady.now().nanoseconds

    def set_timeouts(self):
        timeout = ros_io.seconds_to_ns(self.live['stale_timeout'])
        self.state_fresh.timeout_ns = self.speed_fresh.timeout_ns = timeout
        self.progress.timeout_ns = ros_io.seconds_to_ns(self.live['lockstep_stale_timeout'])

    def set_live(self, values):
        self.live = values
        self.set_timeouts()

    def on_malformed(self, topic):
        """A subscription's handler for bytes the codec refuses: counted and logged like any rejection."""
        return lambda exc: self.monitor.reject(topic, validation.Rejection('malformed', str(exc)))

    def on_joint_states(self, msg):
        """:param msg: joint_state_cdr.JointStateData (stream_io)"""
        stamp_ns = msg.stamp_ns
        rejection = validation.check_vector(msg.position, msg.name, stamp_ns, field='position',
                                            expected_names=self.joint_names, bound=self.live['position_limit'],
                                            last_stamp_ns=self.last_state_stamp)
        if rejection is not None:
            self.monitor.reject('joint_states', rejection)
            return
        if self.event_driven and self.last_state_stamp is not None:
            # The simulator stamps its ticks k*Ts apart: a gap of n periods means n - 1 went unanswered
            # (replaced in the depth-1 queue by a newer one, or skipped by the simulator itself).
            self.dropped_states += max(0, round((stamp_ns - self.last_state_stamp) / self.sample_ns) - 1)
        self.last_state_stamp = stamp_ns
        self.state_fresh.touch(self.now_ns())
        q = np.asarray(msg.position, dtype=float)
        if self.mode == 'realtime':
            self.latest_state = (stamp_ns, q)
            if self.event_driven:
                self.on_tick()
            return
        self.schedule.add_state(stamp_ns, q)
        self.try_step()

    def on_path_speed(self, value):
        """:param value: lambda_dot, 1/s"""
        rejection = checks.check_scalar(value, name='lambda_dot', low=0.0, high=self.live['path_speed_limit'])
        if rejection is not None:
            self.monitor.reject('path_speed', rejection)
            value = 0.0  # keep the sample count aligned, hold the path
        self.speed_fresh.touch(self.now_ns())
        if self.mode == 'realtime':
            self.latest_speed = value
            return
        self.schedule.add_speed(value)
        self.try_step()

    def on_path_speed_stamped(self, msg):
        """Real time: an answer stamped with the pair it is for; an older one than the newest is not used.

        :param msg: joint_state_cdr.JointStateData (stream_io)
        """
        stamp_ns = msg.stamp_ns
        rejection = validation.check_vector(msg.velocity, msg.name, stamp_ns, expected_names=['lambda'],
                                            bound=self.live['path_speed_limit'])
        if rejection is None:
            rejection = checks.check_scalar(msg.velocity[0], name='lambda_dot', low=0.0,
                                            high=self.live['path_speed_limit'])
        if rejection is not None:
            self.monitor.reject('path_speed_stamped', rejection)
            return
        if self.answers.answer(stamp_ns):
            self.latest_speed = float(msg.velocity[0])
            self.speed_fresh.touch(self.now_ns())

    def try_step(self):
        if self.done:
            return
        sample = self.schedule.next_sample(first=self.samples == 0)
        if sample is not None:
            self.step(*sample)

    def set_stale(self, what):
        """Record the stale input ('' when none); log the transitions."""
        if what == self.stale:
            return
        if what:
            self.stale_events += 1
            self.get_logger().warning(f'{what} stale: ' + (
                'zero joint speed command, lambda held' if what == 'joint_states' and self.mode == 'realtime' else
                'lambda_dot ramps to 0' if self.mode == 'realtime' else
                'lock-step loop paused (nothing moves until it arrives)'), throttle_duration_sec=1.0)
        else:
            self.get_logger().info(f'{self.stale} is back', throttle_duration_sec=1.0)
        self.stale = what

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
            zero = np.zeros(kinematics.N_JOINTS)
            self.saturated_pub.publish(self.speeds_out.message(now, velocity=zero))
            return
        self.step(self.latest_state[0], self.latest_state[1], self.realtime_path_speed(now))

    def realtime_path_speed(self, now):
        """The lambda_dot for this real-time sample: the newest answer, or the ramp towards it or 0 (stale)."""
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

    def on_watchdog(self):
        if self.latest_state is not None and self.state_fresh.stale(self.now_ns()):
            self.on_tick()

    def check_lockstep_stale(self):
        if self.done or self.samples == 0 or not self.start_hold.open:
            return  # not started, or the start handshake holds sample 0 (it said what it waits for)
        now = self.now_ns()
        self.set_stale(self.schedule.waiting_for() if self.progress.stale(now) else '')

    def step(self, stamp_ns, q, lambda_dot):
        if self.core.finished:
            self.finish()
            return
        out = self.core.step(q, lambda_dot)
        self.samples += 1
        self.progress.touch(self.now_ns())
        desired = self.speeds_out.message(stamp_ns, velocity=out.q_dot_d)
        saturated = self.speeds_out.message(stamp_ns, velocity=out.q_dot_ds)
        # q_dot_ds first: the simulator's next step (the loop's critical path) waits for it only.
        if self.mode == 'realtime':
            self.saturated_pub.publish(saturated)
            self.desired_pub.publish(desired)
            if self.answers is not None:
                self.answers.sent(stamp_ns)
        else:
            self.publish(self.saturated_pub, saturated)
            self.publish(self.desired_pub, desired)
        if self.marker_decimation and (self.samples - 1) % self.marker_decimation == 0:
            self.publish(self.marker_pub, reference_markers(stamp_ns, self.reference_path_marker, out.p_ref[:3]))
        if (self.samples - 1) % self.state_decimation:
            return
        values = np.concatenate([[out.lam, out.lambda_dot, out.f_dir, out.abs_det], out.p_ref, out.error])
        self.publish(self.state_pub, self.state_out.message(stamp_ns, position=values))

    def publish(self, pub, msg):
        """Publish, or (lock-step, before the start handshake holds) keep it for then."""
        if self.start_hold is None:
            pub.publish(msg)
        else:  # the lock-step stale watch counts from when the sample went out
            self.start_hold.offer(lambda: (pub.publish(msg), self.progress.touch(self.now_ns())), pub)

    def finish(self):
        self.get_logger().info(f'lambda reached {self.core.lam:.6f} after {self.samples} samples: done')
        # Every reader (the recorder's included) has the last sample before the node goes.
        ros_io.close_lockstep(self, self.start_hold, (self.desired_pub, self.saturated_pub, self.state_pub, self.marker_pub))
        self.done = True

    def publish_diagnostics(self):
        if self.done:
            level, message = DiagnosticStatus.OK, 'done'
        elif self.stale:
            level, message = DiagnosticStatus.ERROR, f'stale {self.stale}'
        elif self.samples == 0:
            level, message = DiagnosticStatus.WARN, 'waiting for joint_states'
        else:
            level, message = DiagnosticStatus.OK, 'running'
        now = self.now_ns()

        def age(fresh):
            a = fresh.age_ns(now)
            return 'none' if a is None else f'{a / 1e9:.4f}'
        values = [('samples', self.samples), ('lambda', self.core.lam), ('stale', self.stale or 'none'),
                  ('stale_events', self.stale_events), ('zero_commands', self.zero_commands),
                  ('dropped_joint_states', self.dropped_states),
                  ('joint_states_age_s', age(self.state_fresh)), ('path_speed_age_s', age(self.speed_fresh))]
        values += self.path_speed_diagnostics()
        self.diag_pub.publish(ros_io.diagnostics(self, 'kinematic controller', level, message,
                                                 values + self.monitor.key_values()))

    def path_speed_diagnostics(self):
        """Real time: the answers' counts (path_speed_stamped) and the samples the deceleration bound acted on."""
        if self.mode != 'realtime' or not self.use_topic:
            return []
        values = [('path_speed_ramped', self.ramp.ramps)]
        if self.answers is not None:
            a = self.answers
            lag = a.lag_ns()
            values += [('path_speed_answered', a.answered), ('path_speed_late', a.late),
                       ('path_speed_missing', a.missing), ('path_speed_unknown', a.unknown),
                       ('path_speed_lag_s', 'none' if lag is None else f'{lag / 1e9:.4f}')]
        return values


HELP = ros_io.help_text('kinematic_controller', __doc__.strip().splitlines()[0], TOPICS, SPEC)


def main(args=None):
    sys.exit(ros_io.run_node(KinematicControllerNode, args, HELP))


if __name__ == '__main__':
    main()
