"""ROS 2 helpers for the workspace's own simulator and controller nodes.

What they share with the supervisor (QoS, stamps, parameters, ``run_node``) comes from
``sm_runtime.ros_io`` and ``sm_runtime.validation``; what only they need lives
here, so the product carries none of it.
"""
