"""End to end: a paper case through the real three-process graph, recorded to MCAP, against the batch engine."""

import dataclasses
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from bringup_scripts.experiments.batch import run_batch
from bringup_scripts.experiments.graph import run_graph
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.experiments.trace import FIELDS, summarize

pytestmark = pytest.mark.graph   # the three nodes through bringup


@pytest.fixture(scope='module')
def regular_case4(tmp_path_factory, module_ros_domain):
    out = tmp_path_factory.mktemp('graph')
    config = paper_case('regular', 4)
    started_ns = time.time_ns()
    trace, extra = run_graph(config, str(out), domain_id=module_ros_domain)
    return config, trace, dict(extra, started_ns=started_ns, ended_ns=time.time_ns())


def test_graph_equals_batch_to_1e9(regular_case4):
    config, graph_trace, _ = regular_case4
    batch_trace = run_batch(config)
    assert len(graph_trace) == len(batch_trace) > 5000
    for name in FIELDS:
        np.testing.assert_allclose(graph_trace[name], batch_trace[name], rtol=0, atol=1e-9, err_msg=name)
    ours, ref = summarize(graph_trace, config), summarize(batch_trace, config)
    assert ours['completion_time_s'] == pytest.approx(ref['completion_time_s'], abs=1e-12)
    for key, value in ref['rms'].items():
        assert ours['rms'][key] == pytest.approx(value, abs=1e-9)


def test_message_object_path_equals_batch_to_1e9(tmp_path, ros_domain):
    """serialized_io false (simulator and controller on rclpy message objects): the same numbers, on a
    short stretch of the path (the serialized path runs the whole case above)."""
    config = dataclasses.replace(paper_case('regular', 4), lambda_end=0.8)
    graph_trace, _ = run_graph(config, str(tmp_path), domain_id=ros_domain, serialized_io=False)
    batch_trace = run_batch(config)
    assert len(graph_trace) == len(batch_trace) > 300
    for name in FIELDS:
        np.testing.assert_allclose(graph_trace[name], batch_trace[name], rtol=0, atol=1e-9, err_msg=name)
    params = (tmp_path / 'runs' / config.name / 'params.yaml').read_text()
    assert params.count('serialized_io: false') == 2


def test_bag_decodes_with_rosbags_and_mcap(regular_case4):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from pathlib import Path

    _, trace, extra = regular_case4
    bag = Path(extra['bag'])
    counts_rosbags = {}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            assert msg is not None
            counts_rosbags[connection.topic] = counts_rosbags.get(connection.topic, 0) + 1
    counts_mcap = {}
    files = sorted(bag.glob('*.mcap'))
    with open(files[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, _, decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            counts_mcap[channel.topic] = counts_mcap.get(channel.topic, 0) + 1
    assert counts_rosbags == counts_mcap
    n = len(trace)
    # Every published message is in the bag: one per sample from the controller and supervisor,
    # one per sample (plus the final one) from the simulator.
    assert counts_mcap['/controller_state'] == n
    assert counts_mcap['/joint_speed_desired'] == counts_mcap['/joint_speed_saturated'] == n
    assert counts_mcap['/supervisor_state'] == counts_mcap['/path_speed'] == n
    assert counts_mcap['/joint_states'] == counts_mcap['/clock'] == counts_mcap['/ee_pose'] == n + 1
    assert counts_mcap['/robot_markers'] == n // 20 + 1  # marker_decimation 20: samples 0, 20, ...


def test_sm_analyze_reads_the_bag_alone(regular_case4, tmp_path):
    config, trace, extra = regular_case4
    out = tmp_path / 'analysis'
    proc = subprocess.run([sys.executable, '-m', 'bringup_scripts.tools.analyze', extra['bag'], '--out', str(out),
                           '--no-plots'], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / 'results.json').read_text())
    assert len(results) == 1 and results[0]['case'] == 4
    assert results[0]['rms']['norm'] == pytest.approx(summarize(trace, config)['rms']['norm'], abs=1e-12)
    assert 'Table 1' in proc.stdout


def test_shipped_layouts_reference_only_what_the_bag_has(regular_case4):
    """Every series of the Foxglove and PlotJuggler layouts is a topic and field of this run's bag."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    from sm_view import layouts

    _, _, extra = regular_case4
    first = {}
    with AnyReader([Path(extra['bag'])]) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic not in first:
                first[connection.topic] = reader.deserialize(raw, connection.msgtype)
    for plot in layouts.PLOTS:
        for series in plot.series:
            assert series.topic in first, (plot.title, series)
            value = getattr(first[series.topic], series.field)
            if series.index >= 0:
                assert len(value) > series.index, (plot.title, series)
                # PlotJuggler names a JointState's series by the entry's name: it must be the bag's.
                assert list(first[series.topic].name)[series.index] == series.label, (plot.title, series)
            else:
                assert isinstance(value, float)
    assert set(layouts.topics()) <= set(first)


def test_the_bag_holds_the_arm_as_markers(regular_case4):
    """robot_markers: the arm's links end where ee_pose says the end effector is, in base_shoulder."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    _, _, extra = regular_case4
    poses, markers = {}, []
    with AnyReader([Path(extra['bag'])]) as reader:
        wanted = [c for c in reader.connections if c.topic in ('/ee_pose', '/robot_markers')]
        for connection, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/ee_pose':
                poses[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg.pose.position
            else:
                markers.append(msg)
    assert len(markers) > 200
    for msg in markers[::50]:
        arm, joints, path = msg.markers
        assert arm.header.frame_id == 'base_shoulder' and (arm.ns, joints.ns, path.ns) == ('arm', 'joints', 'ee_path')
        assert len(arm.points) == len(joints.points) == 7
        pose = poses[(arm.header.stamp.sec, arm.header.stamp.nanosec)]
        # Frame 6's origin is the wrist centre + d6 = 0: the end effector the pose reports.
        np.testing.assert_allclose([arm.points[-1].x, arm.points[-1].y, arm.points[-1].z], [pose.x, pose.y, pose.z],
                                   atol=1e-12)
        assert 1 <= len(path.points) <= 2000


def test_the_lockstep_bag_sits_at_its_real_date(regular_case4):
    """log_time = wall clock at the recorder's start + sim time; the header stamps stay sim time from 0."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from pathlib import Path

    _, _, extra = regular_case4
    with open(sorted(Path(extra['bag']).glob('*.mcap'))[0], 'rb') as f:
        for _, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=['/joint_states']):
            first_log, first_stamp = message.log_time, decoded.header.stamp
            break
    assert extra['started_ns'] <= first_log <= extra['ended_ns']
    assert (first_stamp.sec, first_stamp.nanosec) == (0, 0)


def test_the_bag_holds_the_reference_path_as_markers(regular_case4):
    """reference_markers: the whole reference path and the point f(lambda) the controller tracks, in base_shoulder."""
    from pathlib import Path

    from kinematic_controller.node import STATE_NAMES
    from rosbags.highlevel import AnyReader

    config, trace, extra = regular_case4
    p_ref_at, markers = {}, []
    x_ref = [STATE_NAMES.index(name) for name in ('x_ref', 'y_ref', 'z_ref')]
    with AnyReader([Path(extra['bag'])]) as reader:
        wanted = [c for c in reader.connections if c.topic in ('/controller_state', '/reference_markers')]
        for connection, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/controller_state':
                p_ref_at[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg.position[x_ref]
            else:
                markers.append(msg)
    assert len(markers) == (len(trace) - 1) // 20 + 1  # marker_decimation 20: samples 0, 20, ...
    for msg in markers[::25]:
        line, point = msg.markers
        assert line.header.frame_id == point.header.frame_id == 'base_shoulder'
        assert (line.ns, point.ns) == ('reference_path', 'reference_point') and len(line.points) == 400
        np.testing.assert_allclose([line.points[0].x, line.points[0].y, line.points[0].z], config.path_start[:3],
                                   atol=1e-12)
        stamp = (point.header.stamp.sec, point.header.stamp.nanosec)
        np.testing.assert_allclose([point.points[0].x, point.points[0].y, point.points[0].z], p_ref_at[stamp],
                                   atol=1e-12)
