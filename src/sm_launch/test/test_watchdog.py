"""Watchdogs on progress, not totals: ``launcher.runner.StallWatchdog`` with real processes, and
``bag.BagProgress`` reading a bag while ``BagWriter`` writes it. No ROS.

The stall timeouts here only decide when no progress is reported; each test passes on a machine
of any speed (a child's progress steps are 50 ms of sleep apart, far below the timeouts).
"""

import os
import signal
import sys
import threading
import time

import pytest

import sm_bag as bag
from sm_launch.process import LaunchError, ProcessGroup
from sm_launch.runner import StallWatchdog, start_all, supervise
from sm_launch.yaml_launch import ProcessDescription

#: A child that appends one line per step to a file, then exits 0.
STEPPER = '''
import sys, time
path, steps, min_seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
start = time.monotonic()
k = 0
while k < steps or time.monotonic() - start < min_seconds:
    with open(path, 'a') as f:
        f.write(f'{k}\\n')
    k += 1
    time.sleep(0.05)
'''


def lines_in(path):
    def progress():
        try:
            with open(path) as f:
                return sum(1 for _ in f)
        except OSError:
            return None
    return progress


def stepper(tmp_path, steps, min_seconds):
    out = tmp_path / 'steps.txt'
    proc = ProcessDescription('stepper', [sys.executable, '-c', STEPPER, str(out), str(steps), str(min_seconds)],
                              shutdown_on_exit=True)
    return out, proc


def test_a_progressing_run_longer_than_the_stall_timeout_completes(tmp_path):
    """The whole run takes longer than the stall timeout (the child runs for at least 3 timeouts):
    it ends normally, because it never stops advancing."""
    out, proc = stepper(tmp_path, steps=20, min_seconds=3.0)
    group = ProcessGroup(str(tmp_path / 'logs'), dict(os.environ))
    watchdog = StallWatchdog(lines_in(out), 1.0, 'the steps file')
    start_all(group, [proc])
    started = time.monotonic()
    try:
        end = supervise(group, [proc], watchdog=watchdog)
    finally:
        group.stop_all(timeout=3.0)
    assert end.reason == 'shutdown' and end.by == 'stepper'
    assert time.monotonic() - started > 3 * watchdog.stall_timeout  # longer than any total of that size
    assert lines_in(out)() >= 20


def test_a_stopped_process_is_aborted_naming_what_did_not_advance(tmp_path):
    out, proc = stepper(tmp_path, steps=10**9, min_seconds=0.0)
    group = ProcessGroup(str(tmp_path / 'logs'), dict(os.environ))
    progress = lines_in(out)
    watchdog = StallWatchdog(progress, 1.5, 'the steps file', describe=lambda n: f'{n} lines')
    start_all(group, [proc])
    outcome = {}

    def watch():
        try:
            outcome['end'] = supervise(group, [proc], watchdog=watchdog, abort_stop_timeout=1.0)
        except LaunchError as exc:
            outcome['error'] = exc

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 60.0  # only reports that the child never started
        while not (progress() or 0) >= 3:
            assert time.monotonic() < deadline, 'the child never advanced'
            time.sleep(0.05)
        os.kill(group.procs['stepper'].pid, signal.SIGSTOP)
        thread.join(120.0)
        assert not thread.is_alive(), 'the watchdog never ended the stalled launch'
    finally:
        group.stop_all(timeout=3.0)
    text = str(outcome.get('error'))
    assert 'error' in outcome, outcome
    assert 'the steps file did not advance for 1.5 s (last at ' in text and ' lines)' in text, text
    assert 'stopped by a signal (SIGSTOP, a debugger): stepper' in text, text
    assert group.procs['stepper'].returncode is not None


def test_stall_timeout_must_be_positive():
    with pytest.raises(ValueError):
        StallWatchdog(lambda: None, 0.0, 'x')


JOINT_STATE = 'sensor_msgs/msg/JointState'


def test_bag_progress_follows_flushed_chunks_of_a_bag_being_written(tmp_path):
    from mcap_ros2.writer import Writer as Ros2Writer  # an independent CDR encoder for the messages
    import io
    definition = bag.message_definition(JOINT_STATE)

    def cdr(stamp_ns):
        buffer = io.BytesIO()
        writer = Ros2Writer(buffer)
        schema = writer.register_msgdef(JOINT_STATE, definition)
        writer.write_message('/x', schema, {'header': {'stamp': {'sec': stamp_ns // 10**9,
                                                                 'nanosec': stamp_ns % 10**9}}}, 0, 0)
        writer.finish()
        buffer.seek(0)
        from mcap.reader import make_reader
        return next(make_reader(buffer).iter_messages())[2].data

    writer = bag.BagWriter(tmp_path / 'b', fsync=False)
    writer.add_topic('/controller_state', JOINT_STATE)
    writer.add_topic('/joint_states', JOINT_STATE)
    progress = bag.BagProgress(tmp_path / 'b', '/controller_state')
    assert progress.poll() is None
    writer.write('/controller_state', cdr(1_500_000_000), 1, 1)
    writer.write('/joint_states', cdr(9_000_000_000), 2, 2)  # another topic: not counted
    assert progress.poll() is None  # still in the chunk being written
    writer.flush()
    assert progress.poll() == 1_500_000_000
    writer.write('/controller_state', cdr(2_000_000_007), 3, 3)
    writer.flush()
    assert progress.poll() == 2_000_000_007
    writer.close()
    assert progress.poll() == 2_000_000_007
    assert bag.BagProgress(tmp_path / 'b', '/controller_state').poll() == 2_000_000_007  # the closed file, read anew
    assert bag.BagProgress(tmp_path / 'missing', '/controller_state').poll() is None
