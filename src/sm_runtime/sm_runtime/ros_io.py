"""The ROS 2 helpers the supervisor node is built from: QoS, stamps, JointState, parameters, spin.

Only nodes import this; the numerical cores never do. Nodes of your own beside the supervisor
may use it too (the workspace's simulator and controller do; what only they need lives in
``sm_ros_common``).
"""

import ast
import gc
import sys

import rclpy
import rclpy.logging
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from .dds_profile import use_fastdds_profile
from .process import StopSignals, exit_if_stuck

from . import params_check
from .liveness import seconds_to_ns  # noqa: F401 (ros_io.seconds_to_ns for the nodes)

#: Every per-sample stream: reliable (lock-step loses nothing), volatile, a generous queue.
STREAM_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_LAST, depth=100)
#: A lock-step loop output's writer: the same stream with a history deeper than the acknowledgement window
#: (start_gate.ACK_WINDOW), so a reader that falls behind holds the loop instead of losing messages.
LOCKSTEP_WRITER_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                                 history=HistoryPolicy.KEEP_LAST, depth=1000)
#: Real-time inputs: only the newest few samples are kept (a reader behind a flood skips, never queues).
NEWEST_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_LAST, depth=4)
DIAGNOSTICS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST, depth=10)

MODES, TRIGGERS = params_check.MODES, params_check.TRIGGERS


def stamp_to_ns(stamp):
    """builtin_interfaces/Time -> integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp, ns):
    """Write integer nanoseconds into a builtin_interfaces/Time."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def joint_state(stamp_ns, names, position=(), velocity=()):
    """A JointState with the given stamp, names and (float) vectors."""
    msg = JointState()
    set_stamp(msg.header.stamp, stamp_ns)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    return msg


def descriptor(param):
    """The ParameterDescriptor of a :class:`params_check.Param`: type, description, range, choices, read-only.

    The choices go in ``additional_constraints`` as ``one of ('a', 'b')``; rclpy enforces type, range and
    read-only, :func:`declare_parameters` and :func:`watch_parameters` the rest.
    """
    desc = ParameterDescriptor(name=param.name, type=getattr(ParameterType, 'PARAMETER_' + param.type.upper()),
                               description=param.description, read_only=param.read_only)
    if param.choices is not None:
        desc.additional_constraints = f'one of {tuple(param.choices)!r}'
    if param.range is not None and param.type == 'double':
        desc.floating_point_range = [FloatingPointRange(from_value=float(param.range[0]),
                                                        to_value=float(param.range[1]), step=0.0)]
    elif param.range is not None:
        desc.integer_range = [IntegerRange(from_value=int(param.range[0]), to_value=int(param.range[1]), step=1)]
    return desc


def declare_parameters(node, spec):
    """Declare every parameter of ``spec`` (a :class:`params_check.ParamSpec`) and check them; ``{name: value}``.

    ValueError (run_node: one ``error:`` line, exit 2) names the first value the spec refuses.
    """
    values = {p.name: node.declare_parameter(p.name, p.default, descriptor(p)).value for p in spec.params}
    spec.check(values)
    return values


def watch_parameters(node, spec, apply):
    """Live changes: checked against ``spec`` on set (a refusal says why), then ``apply({name: value})`` after set.

    ``apply`` receives the live parameters' values once a change is accepted (validate on set, commit after
    set, as ros2/demos' set_parameters_callback).
    """
    def on_set(params):
        values = {name: node.get_parameter(name).value for name in spec.names}
        values.update((p.name, p.value) for p in params if p.name in values)
        try:
            spec.check(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def after_set(params):
        if any(p.name in spec.live for p in params):
            apply({name: node.get_parameter(name).value for name in spec.live})

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(after_set)


def spin(node, timeout_sec=0.05):
    """Spin with rclpy's EventsExecutor until shutdown (a node with ``timers_first`` True: SingleThreadedExecutor).

    EventsExecutor.spin() busy-loops without running callbacks in rclpy 7.1.6; a loop of
    ``spin_once(timeout_sec=...)`` works and is the fastest way to spin. Its event queue is first in,
    first out: under an input flood a due timer waits behind every queued message. The wait-set
    executor runs the ready timers first and takes one message per subscription per wait, so a flood
    costs the inputs' freshness, never the timers' schedule.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    executor = (SingleThreadedExecutor if node.timers_first else EventsExecutor)(context=node.context)
    executor.add_node(node)
    try:
        while ok(node):
            executor.spin_once(timeout_sec=timeout_sec)
    finally:
        executor.remove_node(node)
        executor.shutdown()


class NodeLifecycle:
    """What :func:`run_node` and :func:`spin` ask of a node, with the defaults of a node that needs none
    of it; every node of the workspace derives from it beside ``rclpy.node.Node``."""

    #: :func:`spin` with the wait-set executor (timers before messages) instead of the EventsExecutor.
    timers_first = False
    #: Set True to end the spin loop (the controller at the end of the path).
    done = False
    #: The process exit code after a normal end.
    exit_code = 0
    #: Logged once, after the parameter checks (the effective parameters, namespace and topics).
    startup_line = None

    def close(self):
        """Called once before ``destroy_node`` (a stop ramp, a last flush)."""


#: The stop request of the running :func:`run_node` (SIGINT, SIGTERM), polled by :func:`ok`.
_stop = StopSignals()


def ok(node):
    """The node should keep spinning: rclpy is up, no stop signal came and the node is not ``done``."""
    return not _stop and rclpy.ok(context=node.context) and not node.done


def wants_help(args):
    """True if ``-h``/``--help`` stands as an argument of its own, also after ``--ros-args``."""
    args = sys.argv[1:] if args is None else list(args)[1:]
    return params_check.split_ros_args(args).wants_help


def _read_params_args(args):
    """Params files and ``-p`` rules of the command line; ParamsError where rcl would refuse them."""
    ros = params_check.split_ros_args(sys.argv[1:] if args is None else list(args)[1:])
    files = [(path, params_check.read_params_file(path)) for path in ros.params_files]
    rules = [params_check.parse_param_rule(rule) for rule in ros.param_rules]
    return files, rules


def _check_node_params(node, files, rules):
    """Unknown parameter names for this node: ParamsError; a params file without its key: a warning."""
    declared = node.list_parameters([], 0).names
    errors, warnings = params_check.check_against_node(files, rules, node.get_fully_qualified_name(), declared)
    for message in warnings:
        node.get_logger().warning(message)
    if errors:
        raise params_check.ParamsError('; '.join(errors) + ' (--help lists the parameters)')


def run_node(node_factory, args=None, help_text=None, spin=spin):
    """The Jazzy ``main()`` of ros2/demos: init, construct, spin, clean up; SIGINT and SIGTERM stop it.

    ``node_factory`` builds a node that derives from :class:`NodeLifecycle`. Returns the process exit
    code: the node's ``exit_code`` (also after SIGINT/SIGTERM). Bad input prints one ``error: ...`` line on stderr and returns 2: ROS arguments or a
    params file rcl refuses, a parameter name the node does not declare under its own key or in a
    ``-p`` rule, a ``ValueError`` from the constructor, or rclpy refusing a value outside its declared
    range or of the wrong type. A params file without an entry for the node is logged as a warning.
    ``--help`` (also after ``--ros-args``) prints ``help_text`` (the node's topics and parameters)
    and returns 0.

    Signals: rclpy's own handlers shut the context down from another thread, which a running
    callback may meet half-way; here a signal only asks the spin loop (:func:`ok`) to end.
    """
    if help_text and wants_help(args):
        print(help_text)
        return 0
    try:
        files, rules = _read_params_args(args)
    except params_check.ParamsError as exc:
        return _error(exc)
    global _stop
    with StopSignals() as stop:
        _stop = stop
        return _run(node_factory, args, spin, files, rules)


def _run(node_factory, args, spin, files, rules):
    use_fastdds_profile()  # before rclpy.init: the participant reads it when it is created
    try:
        _init_quietly(args)
    except RuntimeError as exc:  # rcl's RCLError, UnknownROSArgsError: bad ROS arguments
        if type(exc).__name__ == 'UnknownROSArgsError':
            return _error(f'unknown ROS arguments: {_unknown_args(exc)} (--help lists the ones this node takes)')
        return _error(params_check.rcl_message(exc))
    node = None
    code = 0
    try:
        node = node_factory()
        _check_node_params(node, files, rules)
        if node.startup_line:
            node.get_logger().info(node.startup_line)
        gc.freeze()  # start-up's objects (modules, the node) are never scanned again: short collections
        spin(node)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:  # ParamsError is a ValueError
        code = _error(exc)
    finally:
        with exit_if_stuck(lambda: code):
            if node is not None:
                node.close()
                node.destroy_node()
            rclpy.try_shutdown()
    return code


def _init_quietly(args):
    """``rclpy.init`` with rcl's own log line about bad arguments muted (the exception says it all)."""
    rcl_level = rclpy.logging.get_logger_level('rcl')
    rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    finally:
        if rclpy.logging.get_logger_level('rcl') == rclpy.logging.LoggingSeverity.FATAL:  # no --log-level for it
            rclpy.logging.set_logger_level('rcl', rcl_level)


def _unknown_args(exc):
    """The arguments of an UnknownROSArgsError (its text is a Python list)."""
    text = str(exc.args[0]) if exc.args else str(exc)
    try:
        return ' '.join(ast.literal_eval(text))
    except (ValueError, SyntaxError, TypeError):
        return text


def _error(exc):
    """One ``error: ...`` line on stderr; returns the exit code 2."""
    print(f'error: {" ".join(str(exc).split())}', file=sys.stderr, flush=True)
    return 2


def diagnostics(node, what, level, message, key_values):
    """A DiagnosticArray with one status named ``<node's full name>: <what>``; ``level`` 0 OK, 1 WARN, 2 ERROR."""
    status = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level, name=f'{node.get_fully_qualified_name()}: {what}', message=message,
                              hardware_id='')
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in key_values]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


def help_text(executable, summary, topics, spec):
    """``--help`` text: usage, topics (name, type, direction) and the parameters of ``spec``."""
    lines = [f'usage: {executable} [--help] [--ros-args -p NAME:=VALUE ... --params-file FILE -r FROM:=TO]',
             '', summary, '', 'topics:']
    lines += [f'  {direction:<4} {name:<24} {type_name}' for direction, name, type_name in topics]
    return '\n'.join(lines + ['', 'parameters:'] + spec.help_lines())


class SteadyTimers:
    """Timers on a steady clock for a node's pure runtime classes: ``create(period s, callback)``, ``destroy``."""

    def __init__(self, node, clock):
        self.node, self.clock = node, clock

    def create(self, period, callback):
        return self.node.create_timer(period, callback, clock=self.clock)

    def destroy(self, timer):
        self.node.destroy_timer(timer)


def writer_qos(mode):
    """The QoS of a loop output's writer in ``mode``."""
    return LOCKSTEP_WRITER_QOS if mode == 'lockstep' else STREAM_QOS


def start_hold(node, outputs, settle_time=None, period=0.02, barrier=()):
    """Lock-step delivery (``start_gate.StartHold``) over ``outputs`` = ``[(publisher, roles[, s])]``.

    ``roles``: ``[(role name, resolved topic that node publishes)]``, waived after ``s`` seconds if given;
    ``settle_time``: s the gates must stay open before the first messages go (None:
    ``start_gate.SETTLE_NS``); ``barrier``: ``[(topic, N)]`` (``start_barrier``): an output named there
    waits for N readers matched by its writer. The gates are judged from the node's graph cache (public
    rclpy API: matched count, endpoint lists with node names, QoS compatibility); after the start the
    outputs are paced by the writers' acknowledgements (``wait_for_all_acked``). A steady-clock timer
    polls the hold while it keeps messages.
    """
    from rclpy.clock import Clock, ClockType
    from rclpy.qos import QoSCompatibility, qos_check_compatible
    from .start_gate import SETTLE_NS, GateView, OutputGate, Role, StartHold, fully_qualified

    publishers = {}
    gates = []
    expected = {node.resolve_topic_name(topic): count for topic, count in barrier}
    for output in outputs:
        pub, roles, role_timeout = output if len(output) == 3 else (*output, None)
        gate = OutputGate(pub.topic_name, tuple(Role(name, topic) for name, topic in roles),
                          None if role_timeout is None else seconds_to_ns(role_timeout),
                          expected.get(pub.topic_name, 0))
        publishers[gate.topic] = pub
        gates.append(gate)

    def nodes(infos):
        return [fully_qualified(i.node_namespace, i.node_name) for i in infos]

    me = node.get_fully_qualified_name()

    def observe(gate):
        pub = publishers[gate.topic]
        readers = node.get_subscriptions_info_by_topic(gate.topic)
        # A reader our writer can never match (e.g. transient_local) is left out; compared with our writer's
        # profile as the graph reports it (infinite deadline etc. spelt as the readers' are).
        ours = [i.qos_profile for i in node.get_publishers_info_by_topic(gate.topic)
                if fully_qualified(i.node_namespace, i.node_name) == me]
        if ours:
            readers = [i for i in readers if qos_check_compatible(ours[0], i.qos_profile)[0] != QoSCompatibility.ERROR]
        return GateView(pub.get_subscription_count(), nodes(readers),
                        [nodes(node.get_publishers_info_by_topic(r.publishes)) for r in gate.roles])

    from rclpy.duration import Duration
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    def no_readers_known(name, namespace):
        try:
            return not node.get_subscriber_names_and_types_by_node(name, namespace)
        except RuntimeError:  # it left the graph meanwhile (rclpy's NodeNameNonExistentError)
            return False

    def undiscovered():
        names = [(n, ns) for n, ns in node.get_node_names_and_namespaces() if fully_qualified(ns, n) != me]
        return [fully_qualified(ns, n) for n, ns in names if no_readers_known(n, ns)]

    def acked(writers, wait_ns):
        return all(w.wait_for_all_acked(Duration(nanoseconds=wait_ns)) for w in writers if w is not None)

    def wake():
        if timer.is_canceled():
            timer.reset()

    hold = StartHold(gates, observe, node.get_logger().info, undiscovered=undiscovered, acked=acked,
                     now_ns=lambda: steady.now().nanoseconds, wake=wake,
                     settle_ns=SETTLE_NS if settle_time is None else seconds_to_ns(settle_time))
    # Polls only while something is held (a cancelled timer costs the loop nothing).
    timer = node.create_timer(period, lambda: hold.poll() and timer.cancel(), clock=steady)
    return hold


def close_lockstep(node, hold, writers):
    """A lock-step node's shutdown: :func:`flush`, then one line on how long acknowledgements held it."""
    flush(node, writers)
    if hold is not None and hold.ack_holds:
        node.get_logger().info(f'lock-step: {hold.ack_holds} acknowledgement holds, {hold.ack_held_ns / 1e9:.3f} s in all')


def flush(node, writers, limit_s=3.0):
    """Wait until every matched reader of ``writers`` acknowledged everything; False (and a warning) if not
    within ``limit_s``.

    Lock-step shutdown: what a node sent last reaches its readers (the recorder's included) before it
    goes. Bounded below run_node's shutdown watchdog: a reader that died without leaving the graph
    never acknowledges.
    """
    from rclpy.duration import Duration
    for _ in range(max(1, int(limit_s * 10))):
        if all(w.wait_for_all_acked(Duration(seconds=0.1)) for w in writers):
            return True
        if not rclpy.ok(context=node.context):
            break
    node.get_logger().warning(f'shutdown: a matched reader did not acknowledge the last messages within {limit_s:g} s '
                              '(it may have missed them)')
    return False
