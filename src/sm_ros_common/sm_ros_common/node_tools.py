"""Helpers only the simulator and the controller nodes use: own schedules."""

from sm_runtime import ros_io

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
