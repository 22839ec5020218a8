"""The loop's per-sample streams (JointState, Float64) as CDR bytes or as rclpy message objects.

Serialized (``serialized=True``): publishers send the bytes of ``joint_state_cdr`` (names encoded
once per stream) and subscriptions are ``raw=True``, decoded by the codec. The bytes on the wire
are the same either way, so each end chooses on its own; message objects are the reference path.
Subscription callbacks get the same data either way: a ``joint_state_cdr.JointStateData``
(``stamp_ns``, ``name``, ``position``, ``velocity``, ``effort`` as float64 arrays) or a float.
"""

import numpy as np
from joint_state_cdr import CdrError, JointStateData, JointStateDecoder, JointStateEncoder, decode_float64, encode_float64
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from . import ros_io


def from_message(msg):
    """A JointState message -> ``JointStateData``."""
    return JointStateData(ros_io.stamp_to_ns(msg.header.stamp), msg.header.frame_id, list(msg.name),
                          np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float),
                          np.asarray(msg.effort, dtype=float))


class JointStateOutput:
    """What a JointState publisher sends: ``message(stamp_ns, ...)`` gives bytes or a message object."""

    def __init__(self, names, serialized):
        self.serialized = serialized
        self.names = list(names)
        self.encoder = JointStateEncoder(self.names) if serialized else None

    def message(self, stamp_ns, position=(), velocity=(), names=None):
        if self.serialized:
            return self.encoder.encode(stamp_ns, position, velocity, names=names)
        return ros_io.joint_state(stamp_ns, self.names if names is None else names, position, velocity)


def float64_message(value, serialized):
    """A std_msgs/Float64 with ``value``: CDR bytes or a message object."""
    return encode_float64(value) if serialized else Float64(data=float(value))


def _raw_subscription(node, msg_type, topic, decode, callback, qos, on_error):
    """A ``raw=True`` subscription: ``callback(decode(bytes))``; bytes ``decode`` refuses go to ``on_error``."""
    def on_bytes(data):
        try:
            decoded = decode(data)
        except CdrError as exc:
            if on_error is None:
                raise
            on_error(exc)
            return
        callback(decoded)
    return node.create_subscription(msg_type, topic, on_bytes, qos, raw=True)


def joint_state_subscription(node, topic, callback, qos, serialized, on_error=None):
    """Subscribe to a JointState topic; ``callback(JointStateData)``.

    :param on_error: ``on_error(CdrError)`` for bytes the codec refuses (else the error propagates)
    """
    if not serialized:
        return node.create_subscription(JointState, topic, lambda msg: callback(from_message(msg)), qos)
    return _raw_subscription(node, JointState, topic, JointStateDecoder().decode, callback, qos, on_error)


def float64_subscription(node, topic, callback, qos, serialized, on_error=None):
    """Subscribe to a Float64 topic; ``callback(float)``."""
    if not serialized:
        return node.create_subscription(Float64, topic, lambda msg: callback(msg.data), qos)
    return _raw_subscription(node, Float64, topic, decode_float64, callback, qos, on_error)
