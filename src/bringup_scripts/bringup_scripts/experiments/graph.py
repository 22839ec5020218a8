"""Graph engine: one case through the real three-node graph, recorded to MCAP, analysed from the bag.

Processes (each its own PID, on the run's own ROS domain, localhost-only discovery), as
``bringup_scripts/launch/paper.launch.yaml`` describes them (read by ``launcher.yaml_launch``, run by
``launcher.runner``, the same file ``sm_launch`` and ``ros2 launch`` run): ``sm_record`` first, then
``puma_sim`` (its ``joint_speed_command`` remapped to ``joint_speed_saturated``), in case 4
``sm_speed_supervisor``, and ``kinematic_controller``. The case's parameters reach them in a
per-run params file (``runs/<case>/params.yaml``) that the launch file loads last.
In lock-step every node's writers hold their first message until they have matched all their
readers, the recorder's included (the start barrier), and then never run more than an
acknowledgement window ahead of the slowest reader, so the bag holds every message published.

Real time (``mode='realtime'``): the simulator ticks on its own deadlines, the controller and
supervisor answer each message at once (``RealtimeOptions.trigger``); the per-sample topics the loop
does not need (ee_pose, supervisor_state, optionally controller_state) can be published every N-th
sample only, the recorder left out, and the processes given a nice value or CPUs. The simulator's
own figures (rate, periods, deadline misses, skipped samples) come back in ``extra['realtime']``.

If a process dies or hangs mid-run, the others hold safe (lock-step: nothing advances without
the dead one; real time: their stale-input timeouts stop the robot), and the run ends with a
``LaunchError`` that names the process and how it ended and lists how every other one was
stopped; shared-memory files the dead processes left in /dev/shm are removed.
"""

import json
import os
import sys
from dataclasses import dataclass
from typing import Optional

import yaml

from puma_description import kinematics

from .bag_analysis import RUN_METADATA, trace_from_bag
from sm_launch import yaml_launch
from sm_launch.domains import domain_for_run, release
from sm_launch.process import LaunchError, ProcessGroup, graph_environment
from sm_launch.runner import DEFAULT_STALL_TIMEOUT, StallWatchdog, start_all, supervise
from sm_launch.yaml_launch import find_launch_file

#: Recorded topics and their types.
RECORDED_TOPICS = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'joint_speed_desired': 'sensor_msgs/msg/JointState',
    'joint_speed_saturated': 'sensor_msgs/msg/JointState',
    'controller_state': 'sensor_msgs/msg/JointState',
    'ee_pose': 'geometry_msgs/msg/PoseStamped',
    'robot_markers': 'visualization_msgs/msg/MarkerArray',
    'reference_markers': 'visualization_msgs/msg/MarkerArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
SUPERVISOR_TOPICS = {
    'path_speed': 'std_msgs/msg/Float64',
    'supervisor_state': 'sensor_msgs/msg/JointState',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


@dataclass(frozen=True)
class RealtimeOptions:
    """How the real-time graph runs (lock-step ignores all of it)."""

    trigger: str = 'event'        #: controller/supervisor: 'event' (answer at once) or 'timer' (own 1/Ts timer)
    decimation: int = 1           #: ee_pose and supervisor_state every N-th sample
    state_decimation: int = 1     #: controller_state every N-th sample (the bag's trace then has every N-th)
    record: bool = True           #: start the recorder (without it there is no bag and no trace)
    nice: Optional[int] = None    #: nice value for the three nodes (negative needs root)
    fifo: Optional[int] = None    #: SCHED_FIFO priority (1-99) for the three nodes (needs root; kernel RT throttling applies)
    cpus: Optional[dict] = None   #: {process name: [cpu, ...]} affinity


def node_parameters(config, q0, mode='lockstep', realtime=None, serialized_io=True):
    """``{node_name: {parameter: value}}`` for one case (what config/*.yaml files hold).

    ``serialized_io=False``: the simulator and the controller publish and take message objects (the
    reference path; the supervisor takes its inputs raw either way).

    :raises ValueError: a path the controller node cannot build (only the batch engine has polylines)
    """
    if config.path != 'helix':
        raise ValueError(f'{config.name}: the controller node builds helices only; path {config.path!r} '
                         'runs in the batch engine (bringup_scripts.experiments.batch)')
    n = kinematics.N_JOINTS
    sim = {'mode': mode, 'sample_time': config.sample_time, 'initial_pose': list(config.robot_start),
           'ik_config': config.ik_config}
    if q0 is not None:
        sim['initial_joint_positions'] = [float(v) for v in q0]
    controller = {
        'mode': mode, 'sample_time': config.sample_time, 'path_start': list(config.path_start),
        'path_orientation': config.orientation, 'lambda_end': config.lambda_end, 'gain': config.gain,
        'eps': config.eps, 'saturation': config.saturation, 'joint_speed_max': [config.q_dot_max] * n,
        'path_speed_source': 'topic' if config.supervised else 'constant',
        'constant_path_speed': config.lambda_dot,
    }
    if config.qddot_max is not None and config.saturation != 'none':
        controller['joint_acceleration_max'] = [float(config.qddot_max)]
    params = {'puma_sim': sim, 'kinematic_controller': controller}
    if config.supervised:
        params['sm_speed_supervisor'] = {'mode': mode, 'sample_time': config.sample_time, 'a_f': config.a_f,
                                         'lambda_dot_d': config.lambda_dot}
        if config.switching != 'paper':
            params['sm_speed_supervisor'].update(switching=config.switching, sigma_boundary=config.sigma_boundary)
    if mode == 'realtime' and realtime is not None:
        sim['pose_decimation'] = realtime.decimation
        controller.update(realtime_trigger=realtime.trigger, state_decimation=realtime.state_decimation)
        if config.supervised:
            params['sm_speed_supervisor'].update(realtime_trigger=realtime.trigger,
                                                 state_decimation=realtime.decimation)
    if not serialized_io:
        sim['serialized_io'] = controller['serialized_io'] = False
    return params


def params_yaml(params):
    """A ``--params-file`` document for ``node_parameters``' output."""
    return yaml.safe_dump({node: {'ros__parameters': values} for node, values in params.items()}, sort_keys=False)


def start_barrier(config):
    """``topic:N`` entries: the subscribers each topic has in the graph (its peers and the recorder).

    Every node's writer waits for its N before its first message (a matched reliable writer delivers
    everything after), and the simulator holds sample 0 until every topic has them.
    """
    sup = 1 if config.supervised else 0
    counts = {'joint_states': 2, 'joint_speed_saturated': 2 + sup, 'joint_speed_desired': 1 + sup,
              'controller_state': 1, 'ee_pose': 1, 'robot_markers': 1, 'reference_markers': 1,
              '/clock': 1}
    if config.supervised:
        counts.update({'path_speed': 2, 'supervisor_state': 1})
    return [f'{topic}:{n}' for topic, n in counts.items()]


def progress_watchdog(bag_dir, stall_timeout):
    """A watchdog on the newest controller sample in the bag the recorder is writing.

    Progress is the run's own output as the recorder wrote it: the controller's samples
    (``/controller_state`` header stamps), read from the chunks the recorder flushes every 0.5 s.
    It needs no DDS participant and costs the loop nothing (another process reads the file). CPU
    time of the nodes would not do: an idle node still spends some (timers, discovery), a starved
    one little, and a busy but stuck one a lot. A stalled recorder looks like a stalled run here,
    which in lock-step it is (the bag must hold every sample).
    """
    from sm_bag import BagProgress
    return StallWatchdog(BagProgress(bag_dir, '/controller_state').poll, stall_timeout,
                         f"the controller's samples (/controller_state in {bag_dir})",
                         describe=lambda ns: f'the sample stamped {ns / 1e9:.3f} s')


@dataclass(frozen=True)
class GraphRun:
    """One case's processes, ready to start: what :func:`prepare_graph` wrote and evaluated."""

    processes: list     #: paper.launch.yaml's ProcessDescriptions, in start order
    run_dir: str        #: runs/<case>: params.yaml, logs/
    bag_dir: str        #: bags/<case> (absent until the recorder creates it)
    record_bag: bool
    realtime: RealtimeOptions


def prepare_graph(config, out_dir, mode='lockstep', realtime=None, serialized_io=True, publish_time='receive'):
    """Write ``config``'s params file (start barrier included in lock-step) and evaluate paper.launch.yaml.

    Arguments as :func:`run_graph`'s; an old bag of the case is removed.
    """
    from .batch import initial_joints
    run_dir = os.path.join(out_dir, 'runs', config.name)
    bag_dir = os.path.join(out_dir, 'bags', config.name)
    os.makedirs(run_dir, exist_ok=True)
    if os.path.exists(bag_dir):
        import shutil
        shutil.rmtree(bag_dir)
    q0 = initial_joints(config)  # IK once here, so the simulator starts without the toolbox
    realtime = realtime or RealtimeOptions()
    record_bag = mode == 'lockstep' or realtime.record
    params = node_parameters(config, q0, mode, realtime, serialized_io)
    if mode == 'lockstep':  # each node's writers wait for their readers, the recorder's included
        for node_params in params.values():
            node_params['start_barrier'] = start_barrier(config)
    params_file = os.path.join(run_dir, 'params.yaml')
    with open(params_file, 'w') as f:
        f.write(params_yaml(params))
    return GraphRun(graph_processes(config, mode, params_file, bag_dir, record_bag, run_dir, publish_time),
                    run_dir, bag_dir, record_bag, realtime)


def run_graph(config, out_dir, mode='lockstep', stall_timeout=DEFAULT_STALL_TIMEOUT, domain_id=None, realtime=None,
              serialized_io=True, publish_time='receive'):
    """Run ``config`` through the graph; returns ``(trace, {'bag': path, 'domain_id': id})``.

    ``stall_timeout``: s; the run is aborted (LaunchError) once the bag has had no new controller
    sample for this long (:func:`progress_watchdog`), however long the whole run takes. Without a
    recorder (real time, ``record=False``) nothing watches progress.

    ``serialized_io``: see :func:`node_parameters`. ``publish_time``: the recorder's (``sm_record
    --publish-time``): 'receive' costs half the CPU per message, 'source' keeps the senders' timestamps
    (``bench/bench_graph.py`` reads where a sample's time goes from them).

    ``realtime``: :class:`RealtimeOptions` (default ones if None); with ``record=False`` the trace is None.
    """
    run = prepare_graph(config, out_dir, mode, realtime, serialized_io, publish_time)
    realtime, record_bag, bag_dir, processes = run.realtime, run.record_bag, run.bag_dir, run.processes
    claimed = False
    if domain_id is None:
        domain_id, claimed = domain_for_run()
    group = ProcessGroup(os.path.join(run.run_dir, 'logs'), graph_environment(domain_id))
    watchdog = progress_watchdog(bag_dir, stall_timeout) if record_bag else None
    try:
        start_all(group, processes)
        if mode == 'realtime':
            set_priorities(group, realtime)
        # The controller (on_exit: shutdown) flushed its publishers before exiting; the others are
        # then stopped in reverse start order, the recorder last.
        supervise(group, processes, early_exit_fails=True, watchdog=watchdog)
    except LaunchError as exc:
        raise LaunchError(f'run {config.name} aborted: {exc}') from None
    finally:
        group.stop_all([p.name for p in processes][::-1], timeout=3.0)
        if claimed:
            release(domain_id)
        removed = group.cleanup_shm()
        if removed:
            print(f'bringup: removed {len(removed)} Fast DDS shared-memory files left by dead processes',
                  file=sys.stderr)
    extra = {'domain_id': domain_id, 'mode': mode}
    if mode == 'realtime':
        extra['realtime'] = realtime_stats(os.path.join(group.log_dir, 'puma_sim.log'))
    if not record_bag:
        return None, extra
    if group.procs['sm_record'].returncode != 0:
        raise group.failure('sm_record', 'did not close the bag cleanly')
    trace = trace_from_bag(bag_dir, lockstep=mode == 'lockstep')
    extra.update(bag=bag_dir)
    if mode == 'realtime' and realtime.state_decimation == 1:
        extra['period_stats_s'] = period_stats(trace['t'])
    return trace, extra


def paper_launch_file():
    """``share/bringup_scripts/launch/paper.launch.yaml`` through the ament index."""
    return find_launch_file('bringup_scripts', 'paper.launch.yaml')


#: The recorder's queue per topic in the graph engine: a lock-step bag must hold every sample, and a
#: recorder starved of CPU (a loaded machine) can fall thousands of samples behind the loop.
RECORD_DEPTH = 20000


def launch_arguments(config, mode, params_file, bag_dir, record_bag, publish_time='receive'):
    """paper.launch.yaml's arguments for one case: its scenario, the per-run params file, the bag."""
    topics = dict(RECORDED_TOPICS, **(SUPERVISOR_TOPICS if config.supervised else {}))
    return {
        'scenario': config.scenario, 'mode': mode, 'supervisor': str(config.supervised).lower(),
        'saturation': config.saturation, 'path_speed_source': 'topic' if config.supervised else 'constant',
        'params_file': os.path.abspath(params_file), 'record': str(record_bag).lower(),
        'bag': os.path.abspath(bag_dir),
        'record_topics': ','.join(f'{topic}:{type_name}' for topic, type_name in topics.items()),
        'record_metadata': f'{RUN_METADATA}={json.dumps({"config": json.dumps(config.to_dict())})}',
        'record_depth': str(RECORD_DEPTH), 'record_publish_time': publish_time,
    }


def graph_processes(config, mode, params_file, bag_dir, record_bag, run_dir, publish_time='receive'):
    """The processes paper.launch.yaml starts for one case (recorder, simulator, supervisor, controller)."""
    launch_file = yaml_launch.load(paper_launch_file())
    return launch_file.evaluate(launch_arguments(config, mode, params_file, bag_dir, record_bag, publish_time),
                                params_dir=run_dir)


def set_priorities(group, realtime):
    """Nice value, scheduling class and CPU affinity of the three nodes (only processes this group started)."""
    for name, proc in group.procs.items():
        if name == 'sm_record':
            continue
        try:  # every thread there is now; the ones created later inherit
            tids = [int(t) for t in os.listdir(f'/proc/{proc.pid}/task')]
        except OSError:
            tids = [proc.pid]
        for tid in tids:
            if realtime.nice is not None:
                os.setpriority(os.PRIO_PROCESS, tid, realtime.nice)
            if realtime.fifo is not None:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(realtime.fifo))
            if realtime.cpus and name in realtime.cpus:
                os.sched_setaffinity(tid, realtime.cpus[name])


#: The line the real-time simulator prints at exit.
REALTIME_STATS = 'REALTIME_STATS '


def realtime_stats(log_path):
    """The simulator's ``REALTIME_STATS`` figures (ticks, rate, periods, misses, skipped), {} if absent."""
    try:
        with open(log_path, encoding='utf-8', errors='replace') as f:
            for line in f:
                if line.startswith(REALTIME_STATS):
                    return json.loads(line[len(REALTIME_STATS):])
    except (OSError, ValueError):
        pass
    return {}


def period_stats(t):
    """Achieved controller period in real time: mean rate, p50/p99/max period, s."""
    import numpy as np
    periods = np.diff(np.asarray(t))
    if periods.size == 0:
        return {}
    return {'rate_hz': float(1.0 / np.mean(periods)), 'p50': float(np.percentile(periods, 50)),
            'p99': float(np.percentile(periods, 99)), 'max': float(np.max(periods))}
