"""Hosts apart: the supervisor and the recorder on one host, the simulator and the controller on another.

The two hosts are two network namespaces joined by a veth pair (10.213.7.1/24 and .2/24), so the
only way between them is the network. DDS runs over UDPv4 alone (``sm_runtime/fastdds_udp_profile.xml``:
no shared memory, no data sharing) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``; discovery crosses
the link by multicast (a multicast route over it), and again with no multicast route and
``ROS_STATIC_PEERS`` naming both hosts. Processes in a
namespace still see the machine's /dev/shm, so the test reads every process's memory map while the
loop runs and requires that none maps a Fast DDS segment: the samples went over UDP.

Lock-step across the link equals the batch engine to 1e-9; real time across it keeps the bounds
``test_realtime_graph.py`` checks on one host. Making namespaces needs root (CAP_NET_ADMIN);
where they cannot be made the test is skipped with the reason. The namespaces are named after this
process and removed afterwards, also on failure (removing one removes its end of the veth pair and
so the pair).
"""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from bringup_scripts.experiments.bag_analysis import trace_from_bag
from bringup_scripts.experiments.batch import run_batch
from bringup_scripts.experiments.graph import prepare_graph, progress_watchdog
from bringup_scripts.experiments.scenarios import paper_case
from bringup_scripts.experiments.trace import FIELDS
from sm_launch.process import ProcessGroup, graph_environment
from sm_launch.runner import start_all, supervise
from sm_runtime.dds_profile import FASTDDS_PROFILES_VARIABLES, fastdds_udp_profile_path

pytestmark = pytest.mark.graph   # the paper graph, its processes on two hosts
NETNS = (f'smha{os.getpid()}r', f'smha{os.getpid()}c')  # the recorder's host, the controller's host
ADDRESSES = ('10.213.7.1/24', '10.213.7.2/24')
#: Which host each process of paper.launch.yaml runs on.
HOST_OF = {'sm_record': 0, 'sm_speed_supervisor': 0, 'puma_sim': 1, 'kinematic_controller': 1}
#: What a Fast DDS shared-memory mapping looks like in /proc/PID/maps (transport segments, data sharing).
SHM_MARKERS = ('/dev/shm/fastrtps_', '/dev/shm/fast_datasharing')


def _ip(*args):
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)


def _remove_namespaces():
    for ns in NETNS:
        if ns in _ip('netns', 'list').stdout.split():
            _ip('netns', 'del', ns)


@pytest.fixture(scope='module', params=['multicast', 'static peers'])
def hosts(request):
    """The two namespaces, each with its end of the veth pair up and lo up; ``multicast``: with a
    multicast route over the link (discovery by multicast), ``static peers``: without one (discovery
    only by unicast to ROS_STATIC_PEERS, as where multicast does not pass)."""
    veth = [f'{ns}v' for ns in NETNS]
    steps = [('netns', 'add', NETNS[0]), ('netns', 'add', NETNS[1]),
             ('link', 'add', veth[0], 'type', 'veth', 'peer', 'name', veth[1])]
    for ns, dev, address in zip(NETNS, veth, ADDRESSES):
        steps += [('link', 'set', dev, 'netns', ns), ('-n', ns, 'addr', 'add', address, 'dev', dev),
                  ('-n', ns, 'link', 'set', dev, 'up'), ('-n', ns, 'link', 'set', 'lo', 'up')]
        if request.param == 'multicast':
            steps.append(('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev))
    try:
        for step in steps:
            try:
                done = _ip(*step)
            except FileNotFoundError:
                reason = "network namespaces cannot be made here: no 'ip' command (iproute2)"
                break
            if done.returncode != 0:
                reason = (f"network namespaces cannot be made here: 'ip {' '.join(step)}' failed: "
                          f'{done.stderr.strip()} (needs root or CAP_NET_ADMIN)')
                break
        else:
            reason = None
        if reason:
            print(reason, file=sys.stderr)
            pytest.skip(reason)
        yield NETNS, request.param
    finally:
        _remove_namespaces()


def _shm_mappings(pid):
    try:
        with open(f'/proc/{pid}/maps') as f:
            return {line.split()[-1] for line in f if any(m in line for m in SHM_MARKERS)}
    except OSError:  # exited
        return set()


def _net_namespace(pid):
    try:
        return os.readlink(f'/proc/{pid}/ns/net')
    except OSError:
        return None


def run_across_hosts(hosts, config, out_dir, mode, domain):
    """``config`` through paper.launch.yaml's processes, each on its host; the bag's trace.

    Also checks what makes it hosts apart: every process in its host's namespace, none in ours, and
    no Fast DDS shared-memory segment mapped by any process while the loop runs.
    """
    run = prepare_graph(config, out_dir, mode)
    env = graph_environment(domain)
    for variable in FASTDDS_PROFILES_VARIABLES:
        env.pop(variable, None)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', FASTRTPS_DEFAULT_PROFILES_FILE=fastdds_udp_profile_path())
    namespaces_made, discovery = hosts
    if discovery == 'static peers':  # both hosts: a host's own processes find each other the same way
        env['ROS_STATIC_PEERS'] = ';'.join(a.split('/')[0] for a in ADDRESSES)
    processes = [dataclasses.replace(p, argv=['ip', 'netns', 'exec', namespaces_made[HOST_OF[p.name]], *p.argv])
                 for p in run.processes]
    assert sorted(p.name for p in processes) == sorted(HOST_OF)
    group = ProcessGroup(os.path.join(run.run_dir, 'logs'), env)
    shm_mapped, namespaces, scans = {}, {}, [0]

    def inspect_processes():  # called by supervise() while it waits: never asks to stop
        for name, proc in group.procs.items():
            if proc.poll() is None:
                shm_mapped.setdefault(name, set()).update(_shm_mappings(proc.pid))
                namespaces[name] = _net_namespace(proc.pid) or namespaces.get(name)
        scans[0] += 1
        return False

    try:
        start_all(group, processes)
        supervise(group, processes, early_exit_fails=True, stop_requested=inspect_processes,
                  watchdog=progress_watchdog(run.bag_dir, 60.0))
    finally:
        group.stop_all([p.name for p in processes][::-1], timeout=3.0)
        group.cleanup_shm()
    assert group.procs['sm_record'].returncode == 0, group.log_tail('sm_record')

    assert scans[0] > 0 and sorted(namespaces) == sorted(HOST_OF)
    ours = os.readlink('/proc/self/ns/net')
    recorder_host = {namespaces['sm_record'], namespaces['sm_speed_supervisor']}
    controller_host = {namespaces['puma_sim'], namespaces['kinematic_controller']}
    assert len(recorder_host) == len(controller_host) == 1 and recorder_host != controller_host
    assert ours not in recorder_host | controller_host
    assert all(not files for files in shm_mapped.values()), shm_mapped
    return trace_from_bag(run.bag_dir, lockstep=mode == 'lockstep')


@pytest.mark.slow
def test_lockstep_across_two_hosts_over_udp_equals_the_batch_engine(hosts, tmp_path, ros_domain):
    config = dataclasses.replace(paper_case('regular', 4), lambda_end=2.0)
    trace = run_across_hosts(hosts, config, str(tmp_path), 'lockstep', ros_domain)
    batch = run_batch(config)
    assert trace.finished and len(trace) == len(batch) > 1000
    for name in FIELDS:
        np.testing.assert_allclose(trace[name], batch[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_realtime_across_two_hosts_keeps_the_bounds_of_one_host(hosts, tmp_path, ros_domain):
    """The bounds test_realtime_graph.py checks on one host: the run finishes, the path speed stays in
    [0, lambda_dot_d] and moves the path, the saturated joint speeds within their limit, f_SM in [0, 1]."""
    config = dataclasses.replace(paper_case('regular', 4), lambda_end=2.0)
    trace = run_across_hosts(hosts, config, str(tmp_path), 'realtime', ros_domain)
    assert trace.finished and len(trace) > 500
    # Over the measured rows (NaN: not in the bag), as on one host.
    lambda_dot, q_dot_ds, f_sm = (trace[f][~np.isnan(trace[f])] for f in ('lambda_dot', 'q_dot_ds', 'f_sm'))
    assert np.all(lambda_dot >= 0.0) and np.all(lambda_dot <= config.lambda_dot + 1e-12)
    assert np.max(lambda_dot) > 0.0
    assert np.all(np.abs(q_dot_ds) <= config.q_dot_max + 1e-12)
    assert f_sm.size and np.all((f_sm >= 0.0) & (f_sm <= 1.0))
