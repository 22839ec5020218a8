"""sm_view: a Foxglove WebSocket client connects, subscribes to path_speed and receives the live values;
the shipped layouts reference only what a run has."""

import json
import os
import socket
import struct
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64

from sm_launch.process import graph_environment
from sm_view import layouts
from sm_runtime import ros_io

LAYOUT_DIR = os.path.join(os.path.dirname(__file__), '..', 'src', 'sm_view', 'layouts')


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Publisher:
    def __init__(self, domain_id):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('path_speed_source', context=self.context)
        self.pub = self.node.create_publisher(Float64, 'path_speed', ros_io.STREAM_QOS)

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def viewer(tmp_path, monkeypatch, ros_domain):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    port = free_port()
    log_path = tmp_path / 'sm_view.log'
    log = open(log_path, 'w')
    proc = subprocess.Popen([sys.executable, '-m', 'sm_view.cli', '--port', str(port),
                             '--topic', 'path_speed'], env=graph_environment(ros_domain), stdout=log,
                            stderr=subprocess.STDOUT)
    publisher = Publisher(ros_domain)
    try:
        yield port, publisher, proc, log_path
    finally:
        publisher.close()
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def test_a_websocket_client_receives_live_path_speeds(viewer):
    from websockets.sync.client import connect
    port, publisher, proc, log_path = viewer
    deadline = time.monotonic() + 60.0  # a loaded machine: importing rclpy and foxglove, discovery
    # Connect once the channel exists: a client that connects while foxglove-sdk 0.30.3 adds a
    # channel can get its advertisement but not its subscription ("unknown channel").
    while 'forwarding /path_speed' not in log_path.read_text():
        assert time.monotonic() < deadline and proc.poll() is None, f'sm_view: {log_path.read_text()}'
        publisher.pub.publish(Float64(data=0.0))
        time.sleep(0.1)
    sent, received, channel = [0.0], [], None  # 0.0: what was published while waiting
    # The SDK speaks the Foxglove WebSocket protocol under its own subprotocol name.
    with connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1', 'foxglove.websocket.v1'],
                 open_timeout=5) as ws:
        value = 0.0
        while len(received) < 5:
            assert time.monotonic() < deadline, (f'got {received} for {sent[-5:]}, channel {channel}; sm_view: '
                                                 f'{log_path.read_text()}')
            value += 0.25
            publisher.pub.publish(Float64(data=value))
            sent.append(value)
            try:
                frame = ws.recv(timeout=0.05)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'advertise' and channel is None:
                    for ch in msg['channels']:
                        if ch['topic'] == '/path_speed':
                            channel = ch
                            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': 7, 'channelId': ch['id']}]}))
                continue
            opcode, subscription, _log_time = struct.unpack_from('<BIQ', frame)
            assert opcode == 1 and subscription == 7
            payload = frame[13:]
            received.append(struct.unpack_from('<d', payload, 4)[0])  # CDR: 4-byte header, then the double
    assert channel['encoding'] == 'cdr' and channel['schemaName'] == 'std_msgs/msg/Float64'
    assert channel['schemaEncoding'] == 'ros2msg' and 'float64 data' in channel['schema']
    assert set(received) <= set(sent) and received == sorted(received)


def test_busy_port_is_one_line_exit_2(tmp_path, ros_domain):
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.run([sys.executable, '-m', 'sm_view.cli', '--port', str(port)],
                              env=graph_environment(ros_domain), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sm_view: error:'), proc.stderr


def test_help():
    proc = subprocess.run([sys.executable, '-m', 'sm_view.cli', '--help'], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0 and 'Foxglove' in proc.stdout


def test_shipped_layout_files_are_the_generated_ones():
    for name, make in layouts.FILES.items():
        with open(os.path.join(LAYOUT_DIR, name)) as f:
            assert f.read() == make(), f'{name}: run python -m sm_view.layouts --write src/sm_view/layouts'
    config = json.loads(layouts.FILES['paper.foxglove.json']())
    panels = set(config['configById'])
    placed = set()

    def walk(node):
        if isinstance(node, str):
            placed.add(node)
        else:
            walk(node['first'])
            walk(node['second'])
    walk(config['layout'])
    assert placed == panels
