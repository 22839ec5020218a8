"""``sm_view``: serve the running graph to Foxglove over its WebSocket protocol (foxglove-sdk).

Usage::

    sm_view [--port 8765] [--host 127.0.0.1] [--topic NAME ...] [--use-sim-time] [--ros-args ...]

Every topic of the ROS graph (or only the ``--topic`` ones), discovered as it appears, is
forwarded as received: the CDR bytes of a ``raw=True`` subscription on a Foxglove channel with
message encoding ``cdr`` and the ``ros2msg`` schema rosbag2 writes into MCAP, so Foxglove decodes
it as it decodes a bag. Open ``ws://HOST:PORT`` in Foxglove ("Open connection", Foxglove
WebSocket) and load ``share/sm_view/layouts/paper.foxglove.json``.

An observer never changes the motion: the subscriptions are best effort with a short queue (a
slow viewer never makes a publisher wait or resend), and nothing is ever published to the graph.
The log time of each message is the node's clock (sim time with ``--use-sim-time``).
"""

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

import sm_bag as bag
from sm_runtime.process import StopSignals, own_arguments, ros_arguments, ros_context

#: An observer's QoS: best effort (matches reliable publishers, never asks for resends), short queue.
VIEW_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST, depth=10)
#: Seconds between looks at the graph for new topics.
DISCOVERY_PERIOD = 0.5
#: rclpy's own topics, not part of a run.
IGNORED = ('/rosout', '/parameter_events')


class Viewer(Node):
    """Subscribes to the graph's topics and logs every message on a Foxglove channel of the same name."""

    def __init__(self, wanted, use_sim_time, context, channel_factory):
        super().__init__('sm_view', context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)])
        self.wanted = set(wanted)
        self.channel_factory = channel_factory
        self.forwarded = {}   # resolved topic -> (subscription, channel)
        self.skipped = set()  # topics whose type has no installed definition
        self.messages = 0
        self.discover()
        self.create_timer(DISCOVERY_PERIOD, self.discover)

    def discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.forwarded or topic in self.skipped or topic in IGNORED:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            type_name = types[0]
            try:
                schema = bag.message_definition(type_name)
                msg_type = bag.message_class(type_name)
            except bag.BagError as exc:
                self.skipped.add(topic)
                self.get_logger().warning(f'{topic}: not forwarded ({" ".join(str(exc).split())})')
                continue
            channel = self.channel_factory(topic, type_name, schema)
            sub = self.create_subscription(msg_type, topic, lambda data, c=channel: self.forward(c, data),
                                           VIEW_QOS, raw=True)
            self.forwarded[topic] = (sub, channel)
            self.get_logger().info(f'forwarding {topic} ({type_name})')

    def forward(self, channel, data):
        channel.log(bytes(data), log_time=self.get_clock().now().nanoseconds)
        self.messages += 1


def foxglove_channel(topic, type_name, schema_text):
    import foxglove
    return foxglove.Channel(topic, message_encoding='cdr',
                            schema=foxglove.Schema(name=type_name, encoding='ros2msg', data=schema_text.encode()))


def build_parser():
    parser = argparse.ArgumentParser(prog='sm_view', description=__doc__.strip().splitlines()[0],
                                     epilog='ROS arguments (--ros-args -r __ns:=/arm ...) are passed to the node.')
    parser.add_argument('--host', default='127.0.0.1', help='address to serve on (default: %(default)s)')
    parser.add_argument('--port', type=int, default=8765, help='WebSocket port (default: %(default)s; 0 picks one)')
    parser.add_argument('--topic', action='append', default=[], metavar='NAME',
                        help='forward only this resolved topic (repeatable; default: every topic)')
    parser.add_argument('--use-sim-time', action='store_true', help='log times from /clock (lock-step runs)')
    return parser


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(own_arguments('sm_view', argv, parser))
    if not 0 <= args.port <= 65535:
        parser.error(f'--port must be in 0..65535, got {args.port}')
    topics = [t if t.startswith('/') else '/' + t for t in args.topic]

    import foxglove
    try:
        server = foxglove.start_server(name='sm-speed-supervisor', host=args.host, port=args.port)
    except Exception as exc:  # foxglove raises its own RuntimeError subclass for a busy port  # noqa: BLE001
        print(f'sm_view: error: cannot serve on {args.host}:{args.port}: {" ".join(str(exc).split())}',
              file=sys.stderr)
        return 2
    with StopSignals() as stop:
        return serve(server, topics, args, ros_arguments(argv), stop)


def serve(server, topics, args, ros_args, stop):
    """Forward ``topics`` to the Foxglove ``server`` until ``stop``; returns the exit code."""
    node = None
    cleanups = [server.stop]
    try:
        with ros_context('sm_view', ros_args, cleanups) as context:
            node = Viewer(topics, args.use_sim_time, context, foxglove_channel)
            cleanups.append(node.destroy_node)
            executor = SingleThreadedExecutor(context=context)
            cleanups.append(executor.shutdown)
            executor.add_node(node)
            print(f'sm_view: serving ws://{args.host}:{server.port} (Foxglove WebSocket)', file=sys.stderr, flush=True)
            while not stop and rclpy.ok(context=context):
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    if node is not None:
        print(f'sm_view: forwarded {node.messages} messages on {len(node.forwarded)} topics', file=sys.stderr)
    return 0

if __name__ == '__main__':
    sys.exit(main())
