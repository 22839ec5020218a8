"""``visualization_msgs/Marker`` builders for the arm (``puma_sim``) and the reference path (``kinematic_controller``).

Both are drawn in the robot's base frame, ``base_shoulder`` (``puma_description.urdf_model.BASE_FRAME``),
so a 3D view (Foxglove) shows the actual and the reference end-effector paths together.
"""

import numpy as np
from geometry_msgs.msg import Point
from sm_runtime import ros_io
from visualization_msgs.msg import Marker

#: The frame of every marker: the paper's base frame, the URDF's root link.
MARKER_FRAME = 'base_shoulder'


def marker(stamp_ns, marker_id, ns, kind, points, width, rgba):
    """One Marker of ``kind`` (e.g. ``Marker.LINE_STRIP``) through ``points`` (m, rows x y z), ``width`` m, RGBA 0..1."""
    out = Marker(ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    out.header.frame_id = MARKER_FRAME
    ros_io.set_stamp(out.header.stamp, stamp_ns)
    out.pose.orientation.w = 1.0
    out.scale.x = out.scale.y = out.scale.z = width
    out.color.r, out.color.g, out.color.b, out.color.a = rgba
    # tolist() gives Python floats in one call (a third less time than float() per value; the arm's
    # trail is built on the simulator's loop).
    out.points = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(points, dtype=float).reshape(-1, 3).tolist()]
    return out
