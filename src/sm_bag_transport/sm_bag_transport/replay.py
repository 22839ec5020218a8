"""``sm_replay``: republish a recorded MCAP bag (rosbag2 layout) into a live ROS 2 graph.

Our stand-in for ``ros2 bag play`` (not on PyPI). It plays our own bags (``sm_record``,
``sm_paper --engine graph``) and any rosbag2 MCAP bag whose channels are CDR with ``ros2msg``
schemas: a bag directory or a bare ``.mcap`` file.

Messages go out as the recorded CDR bytes (``Publisher.publish(bytes)``), so any type whose Python
package is installed replays without being decoded. The QoS of each topic is rebuilt from the
channel's ``offered_qos_profiles``: the reliability and durability the recorded publishers agreed
on (reliable / volatile when they disagree or the bag says nothing), keep_last with the largest
valid offered depth (discovered endpoints report history 'unknown' and depth 0: then
``DEFAULT_DEPTH``); :func:`sm_bag.playback_qos` does it. Deadline, lifespan and
liveliness are not replayed. ``--qos-*`` override.

Timing: message i goes out at ``wall_start + (t_i - t_start) / rate``, t the log time; pausing
freezes the bag clock, a step jumps it to the stepped message. Flow control for lock-step
consumers: ``--wait-for-subscribers``, ``--wait-acked`` and ``--wait-reply TOPIC:REPLY`` (one
REPLY message per TOPIC message, e.g. the supervisor's path_speed per joint_speed_saturated).

This module checks the bag and starts the player. The parts, each importing no rclpy but the
last: :mod:`.options` (arguments), :mod:`.playback_source` (topic selection, QoS, the messages in
playback order), :mod:`.playback_clock` (schedule, pause, step, keys, progress line),
:mod:`.control_input` (keys from a TTY or FIFO) and :mod:`.player` (the node). The bag's topics,
QoS and raw messages come from :mod:`sm_bag` (``bag_info``, ``playback_qos``,
``read(..., decode=False)``).
"""

import sys

import sm_bag as bag
from sm_bag.cli import checks
from sm_runtime.process import StopSignals, own_arguments, ros_arguments, ros_context

from .control_input import ControlInput
from .options import CONTROL_HELP, EXIT_FAILURE, EXIT_OK, EXIT_USAGE, PROG, ReplayError, ReplayTimeout, _NS, build_parser
from .playback_source import MessageSource, check_types, select_topics, skip_uninstalled_empty, topic_qos
from .player import Player



def main(argv=None) -> int:
    """Entry point of ``sm_replay``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(own_arguments(PROG, argv, parser))
    ros_args = ros_arguments(argv)

    def fail(message, code):
        print(f'{PROG}: error: {message}', file=sys.stderr, flush=True)
        return code

    controls = None
    try:
        # Every chunk, also of topics not replayed: a damaged bag is refused before anything is sent.
        if not checks.check(PROG, args.bag, args.ignore_crc):
            return EXIT_USAGE
        info = bag.bag_info(args.bag)
        selection = select_topics(list(info.topics), args.topics, args.exclude, args.remap, bool(args.clock))
        selection = skip_uninstalled_empty(info, selection)
        check_types(info, list(selection.outputs))
        for topic in selection.outputs:
            topic_qos(info.topics[topic], args)     # a recorded QoS text that is not rosbag2's
        if args.wait_reply:
            trigger = bag.resolve_topic(args.wait_reply[0], selection.outputs)
            if trigger is None:
                raise ReplayError(f'--wait-reply: {args.wait_reply[0]} is not a replayed topic '
                                  f'(replayed: {", ".join(selection.outputs)})')
            args.wait_reply = (trigger, args.wait_reply[1])
        source = MessageSource(info, list(selection.outputs), args.order,
                               check_crcs=not args.ignore_crc)
        if source.start_ns is None:
            raise ReplayError(f'bag {args.bag} has no message on the replayed topics')
        # What the bag holds against what it says it holds: a shortfall is refused (exit 1) unless --allow-short.
        held = bag.count_messages(args.bag, list(selection.outputs), check_crcs=not args.ignore_crc)
        if not checks.check_counts(PROG, args.bag, held, list(selection.outputs), args.allow_short):
            return EXIT_FAILURE
        source.held = held
        if source.end_ns is not None and args.start_offset and \
                source.start_ns + args.start_offset * _NS > source.end_ns:
            raise ReplayError(f'--start-offset {args.start_offset:g} s is past the end of the bag '
                              f'({(source.end_ns - source.start_ns) / _NS:.3f} s long)')
        controls = ControlInput(args.control)
        if args.start_paused and controls.fd is None:
            raise ReplayError('--start-paused needs a control input: a TTY on stdin, --control stdin or --control FIFO')
    except (bag.BagError, ReplayError) as exc:
        if controls is not None:
            controls.close()
        return fail(exc, EXIT_USAGE)
    except OSError as exc:
        return fail(f'{args.bag}: {exc.strerror or exc}', EXIT_USAGE)
    if not args.quiet:
        for note in selection.notes:
            print(f'{PROG}: note: {note}', file=sys.stderr)
        if controls.fd is not None:
            print(f'{PROG}: controls from {controls.source}: {CONTROL_HELP}', file=sys.stderr, flush=True)
    return _run(ros_args, args, info, source, selection, controls, fail)


def _run(ros_args, args, info, source, selection, controls, fail):
    from rclpy.executors import ExternalShutdownException

    outcome = {'code': EXIT_OK}
    cleanups = [controls.close]
    # The stop flag is polled between messages; the wakeup pipe ends any sleep.
    with StopSignals(wakeup=True) as stop, \
            ros_context(PROG, ros_args, cleanups, exit_code=lambda: outcome['code']) as context:
        try:
            player = Player(args, info, source, selection, context, stop, controls)
            cleanups.append(player.close)
            player.run()
            if player.short:
                outcome['code'] = EXIT_FAILURE
        except (bag.BagError, ReplayError) as exc:
            outcome['code'] = fail(exc, EXIT_USAGE)
        except ReplayTimeout as exc:
            outcome['code'] = fail(exc, EXIT_FAILURE)
        except ExternalShutdownException:
            pass
    return outcome['code']

if __name__ == '__main__':
    sys.exit(main())
