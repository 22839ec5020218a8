"""The Fast DDS profile every process of a lock-step graph runs with (no rclpy: launchers use it too)."""

import os

#: Environment variables Fast DDS (Jazzy: 2.14) reads its default XML profiles from.
FASTDDS_PROFILES_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def fastdds_profile_path():
    """This package's Fast DDS profile: reliable writers' heartbeat every 50 ms (see the file)."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_profile.xml')


def fastdds_udp_profile_path():
    """The same writers over UDPv4 only, no shared memory: processes on hosts apart (docs/hosts.md)."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_udp_profile.xml')


def use_fastdds_profile(env=os.environ):
    """Point Fast DDS at :func:`fastdds_profile_path` unless ``env`` names profiles of its own.

    Lock-step writers wait for acknowledgements, which readers send when a writer's heartbeat asks;
    at Fast DDS's default period (3 s) each such wait would hold the loop that long.
    """
    if not any(env.get(v) for v in FASTDDS_PROFILES_VARIABLES):
        env[FASTDDS_PROFILES_VARIABLES[0]] = fastdds_profile_path()
    return env
