"""sm_runtime.process in real processes: signals become a stop request, a second one ends the process,
a stuck shutdown cannot keep a finished process alive, ROS arguments are split off as rclpy does."""

import os
import select
import signal
import subprocess
import sys
import textwrap

import pytest

from sm_runtime.process import StopSignals, exit_if_stuck, own_arguments, ros_arguments

#: Prints 'ready', then the count of stop requests after each; prints the first signal's name and
#: exits 0 after ``wanted`` requests.
CHILD = textwrap.dedent('''
    import os, select, sys
    from sm_runtime.process import StopSignals
    wanted, repeat_exits = int(sys.argv[1]), sys.argv[2] == 'exit'
    with StopSignals(wakeup=True, repeat_exits=repeat_exits) as stop:
        print('ready', flush=True)
        seen = 0
        while seen < wanted:
            if len(stop.requested) == seen:
                select.select([stop.fileno], [], [])    # woken by each signal
                os.read(stop.fileno, 16)
                continue
            seen += 1
            print(seen, flush=True)
        print(stop.name, flush=True)
''')


def child(wanted, mode):
    proc = subprocess.Popen([sys.executable, '-c', CHILD, str(wanted), mode], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == 'ready\n'
    return proc


def test_a_signal_is_a_stop_request_and_a_second_one_ends_the_process_at_once():
    proc = child(2, 'exit')
    proc.send_signal(signal.SIGTERM)
    assert proc.stdout.readline() == '1\n'
    proc.send_signal(signal.SIGINT)      # the second request: the handler ends the process
    assert proc.wait() == 128 + signal.SIGINT
    proc = child(1, 'exit')
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate()
    assert proc.returncode == 0 and out.split() == ['1', 'SIGTERM']


def test_a_launcher_counts_repeated_signals_instead_of_exiting():
    proc = child(3, 'count')
    for count in (1, 2, 3):
        proc.send_signal(signal.SIGINT)     # the next one only once this one was counted (no coalescing)
        assert proc.stdout.readline() == f'{count}\n'
    out, _ = proc.communicate()
    assert proc.returncode == 0 and out.split() == ['SIGINT']


def test_outside_the_main_thread_nothing_is_installed():
    import threading
    seen = []
    before = signal.getsignal(signal.SIGINT)    # SIG_IGN under a shell's background job

    def body():
        with StopSignals() as stop:
            seen.append((stop.requested, stop.fileno, signal.getsignal(signal.SIGINT)))
    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == [([], None, before)]


def test_a_stuck_block_ends_the_process_with_the_exit_code_it_had():
    code = 'from sm_runtime.process import exit_if_stuck\nimport threading\n' \
           'with exit_if_stuck(lambda: 7, timeout=0.2):\n    threading.Event().wait()\n'
    assert subprocess.run([sys.executable, '-c', code]).returncode == 7
    with exit_if_stuck(9, timeout=60.0):
        pass                            # a block that ends cancels it: this process goes on


def test_only_the_ros_arguments_go_to_rcl():
    argv = ['b', '--remap', 'a:=c', '--ros-args', '--log-level', 'warn', '--', '--loop']
    assert own_arguments('prog', argv) == ['b', '--remap', 'a:=c', '--loop']
    assert ros_arguments(argv) == ['--ros-args', '--log-level', 'warn']
    assert ros_arguments(['b']) == [] and own_arguments('prog', ['b']) == ['b']


def test_own_arguments_leaves_out_the_ros_arguments():
    assert own_arguments('prog', ['bag', '--ros-args', '-r', 'a:=b', '--', '--loop']) == ['bag', '--loop']
    assert own_arguments('prog', ['bag']) == ['bag']
    with pytest.raises(ValueError):
        own_arguments('prog', ['--ros-args', '-r'])


def test_the_wakeup_pipe_is_closed_on_exit():
    with StopSignals(wakeup=True) as stop:
        fd = stop.fileno
        os.kill(os.getpid(), signal.SIGTERM)
        assert select.select([fd], [], [], 5.0)[0] == [fd]
        assert stop.requested == [signal.SIGTERM]
    assert stop.fileno is None
    with pytest.raises(OSError):
        os.fstat(fd)


def test_interruptible_takes_sigterm_as_ctrl_c_and_runs_the_finally_blocks():
    code = textwrap.dedent('''
        import sys, threading
        from sm_runtime.process import interruptible
        def body():
            try:
                print('running', flush=True)
                threading.Event().wait()
            finally:
                print('stopped what it started', flush=True)
        sys.exit(interruptible(body, 'prog: interrupted'))
    ''')
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == 'running\n'
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate()
    assert proc.returncode == 130 and out == 'stopped what it started\n' and err == 'prog: interrupted\n'
