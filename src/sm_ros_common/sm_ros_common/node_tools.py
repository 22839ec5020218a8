"""Helpers only the simulator and the controller nodes use: live timeouts, own schedules."""

from sm_speed_supervisor import ros_io
from sm_speed_supervisor.validation import check_positive

def set_positive_live(node, params, names):
    """``on_set_parameters`` for nodes whose live parameters ``names`` must all be finite and > 0.

    Checks the change, stores it in ``node.live`` and calls ``node.set_timeouts()``; a refusal says
    what is allowed.
    """
    values = ros_io.changed_values(node.live, params)
    try:
        for name in names:
            check_positive(name, values[name])
    except ValueError as exc:
        return ros_io.reject(str(exc))
    node.live = {k: float(values[k]) for k in names}
    node.set_timeouts()
    return ros_io.ACCEPT


def spin_own_schedule(node, timeout_sec=0.05):
    """Like ``ros_io.spin``, but a node with a ``spin_loop(executor)`` method (the real-time simulator) runs it."""
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        loop = getattr(node, 'spin_loop', None)
        if loop is not None:
            loop(executor)
        while ros_io.ok(node):
            executor.spin_once(timeout_sec=timeout_sec)
    finally:
        executor.remove_node(node)
        executor.shutdown()
