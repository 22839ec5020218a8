"""Every executable works from an activated ``.venv`` (``source .venv/bin/activate``), without
``tools/run`` and without ``AMENT_PREFIX_PATH``.

The bag library reads message definitions through the ament index; with the PyPI wheels the
message packages are in the venv, which activation does not put on ``AMENT_PREFIX_PATH``.
``sm_record`` must record there, and where the index cannot be found it must say so at start,
before announcing that it records.
"""

import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from sm_bag import ament
from sm_launch.process import ProcessGroup

VENV = Path(sys.prefix)
EXECUTABLES = ['puma_sim', 'kinematic_controller', 'sm_speed_supervisor', 'sm_paper', 'sm_record',
               'sm_replay', 'sm_bag_recover', 'sm_info', 'sm_analyze', 'sm_view']
COUNT = 25

pytestmark = pytest.mark.skipif(
    not ament.holds_ament_index(sys.prefix),
    reason='the ROS packages are not in this venv (system ROS: source its setup.bash instead)')


def activated_environment(domain_id=None):
    """What a shell has after ``source .venv/bin/activate`` with nothing else set up, on ``domain_id`` (none:
    ROS_DOMAIN_ID unset)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'VIRTUAL_ENV', 'ROS_DOMAIN_ID')}
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


def in_venv(command):
    """argv running the shell ``command`` after activating the venv (``exec``: signals reach it)."""
    return ['bash', '-c', f'source "{VENV}/bin/activate" && exec {command}']


def test_activation_leaves_ament_prefix_path_unset_and_puts_the_venv_first(module_ros_domain):
    proc = subprocess.run(in_venv('bash -c \'echo "${AMENT_PREFIX_PATH-unset}"; command -v sm_record\''),
                          env=activated_environment(module_ros_domain), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    unset, where = proc.stdout.split()
    assert unset == 'unset'
    assert where == str(VENV / 'bin' / 'sm_record')


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_every_executable_answers_help(exe, module_ros_domain):
    proc = subprocess.run(in_venv(f'{exe} --help'), env=activated_environment(module_ros_domain), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'usage' in proc.stdout.lower() or exe in proc.stdout


#: Publishes COUNT Float64 and COUNT JointState (Header: definitions of three packages) once the
#: recorder is matched, and waits until the recorder has acknowledged them all (reliable QoS).
PUBLISHER = f'''
import sys, time
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node('venv_publisher')
speed = node.create_publisher(Float64, 'speed', {COUNT})
joints = node.create_publisher(JointState, 'joints', {COUNT})
deadline = time.monotonic() + 60
while not (speed.get_subscription_count() and joints.get_subscription_count()):
    if time.monotonic() > deadline:
        sys.exit('error: the recorder did not subscribe within 60 s')
    rclpy.spin_once(node, timeout_sec=0.05)
for k in range({COUNT}):
    speed.publish(Float64(data=0.5 * k))
    joints.publish(JointState(name=['a', 'b'], position=[float(k), -float(k)]))
assert speed.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
assert joints.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
print('published', flush=True)
node.destroy_node()
rclpy.shutdown()
'''


def read_with_rosbags(bag_dir):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    found = {}
    with AnyReader([Path(bag_dir)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _t, raw in reader.messages():
            found.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    return found


def test_sm_record_from_the_activated_venv_records_what_rosbags_reads(tmp_path, module_ros_domain):
    bag_dir = tmp_path / 'bag'
    group = ProcessGroup(str(tmp_path / 'logs'), activated_environment(module_ros_domain))
    try:
        group.start('sm_record', in_venv(
            f'sm_record --output {bag_dir} --topic speed:std_msgs/msg/Float64 '
            f'--topic joints:sensor_msgs/msg/JointState'))
        group.start('publisher', in_venv(f'python -c {shlex.quote(PUBLISHER)}'))
        group.wait_for('publisher', timeout=120, watch=['sm_record'])
        assert group.stop('sm_record', timeout=20) == 0, group.log_tail('sm_record')
    finally:
        group.stop_all()
    log = group.log_tail('sm_record', 50)
    assert 'recording 2 topics' in log and 'error' not in log, log
    found = read_with_rosbags(bag_dir)
    assert [m.data for m in found['/speed']] == [0.5 * k for k in range(COUNT)]
    assert [list(m.position) for m in found['/joints']] == [[float(k), -float(k)] for k in range(COUNT)]

    # sm_replay publishes it and sm_bag_recover rewrites it, from the same shell.
    proc = subprocess.run(in_venv(f'sm_replay --rate 20 {bag_dir}'), env=activated_environment(module_ros_domain),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert f'published {2 * COUNT} of {2 * COUNT} messages' in proc.stderr, proc.stderr

    proc = subprocess.run(in_venv(f'sm_bag_recover {bag_dir} --output {tmp_path / "copy"}'),
                          env=activated_environment(module_ros_domain), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert [m.data for m in read_with_rosbags(tmp_path / 'copy')['/speed']] == [0.5 * k for k in range(COUNT)]


def test_sm_record_without_an_ament_index_fails_at_start_with_one_line(tmp_path, module_ros_domain):
    """An interpreter whose prefix holds no index and no AMENT_PREFIX_PATH: refuse before recording."""
    bag_dir = tmp_path / 'bag'
    # The same recorder with sys.prefix pointing at an empty directory (as a system Python would).
    code = (f'import sys; sys.prefix = {str(tmp_path)!r}; sys.argv[0] = "sm_record"; '
            'from sm_bag_transport.record import main; sys.exit(main())')
    proc = subprocess.run(
        in_venv(f"python -c {shlex.quote(code)} --output {bag_dir} --topic speed:std_msgs/msg/Float64"),
        env=activated_environment(module_ros_domain), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_record: error: '), proc.stderr
    assert 'AMENT_PREFIX_PATH' in lines[0] and 'std_msgs' in lines[0]
    assert 'recording' not in proc.stderr
    assert not bag_dir.exists()


@pytest.mark.slow
@pytest.mark.graph
def test_sm_paper_and_sm_analyze_from_the_activated_venv(tmp_path):
    """The graph engine's recorder child inherits the venv's environment; the bag analyses alone."""
    env = activated_environment()   # sm_paper claims its own domain
    proc = subprocess.run(in_venv(f'sm_paper --scenario regular --case 1 --no-plots --out {tmp_path / "paper"}'),
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    bag_dir = tmp_path / 'paper' / 'bags' / 'regular-case1'
    found = read_with_rosbags(bag_dir)     # case 1: no supervisor, no path_speed
    assert found['/joint_states'] and found['/joint_speed_saturated'] and found['/clock']
    proc = subprocess.run(in_venv(f'sm_analyze --no-plots --out {tmp_path / "analysis"} {bag_dir}'),
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / 'analysis' / 'results.json').is_file()
