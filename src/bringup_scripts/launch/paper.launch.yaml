# The paper's graph (§4): puma_sim, kinematic_controller, sm_speed_supervisor (optional) and the
# sm_record bag recorder (optional), on one namespace. Parameters: each package's
# config/<scenario>.yaml (case 4 of the scenario), then these arguments, then params_file.
# When the controller reaches the end of the path it exits and the launch ends (on_exit: shutdown).
#
#   sm_launch bringup_scripts paper.launch.yaml scenario:=singular bag:=out/my-bag
#   ros2 launch bringup_scripts paper.launch.yaml scenario:=singular bag:=out/my-bag
#
# In lock-step the nodes hold their first messages until their peers and every subscriber already
# discovered are matched, and then never run ahead of a reader's acknowledgements (docs/startup.md);
# start_barrier, in params_file, names the readers (the recorder's) a complete bag needs whatever
# the machine's load: sm_paper gives it. See docs/launch.md.
launch:
- arg:
    name: scenario
    default: regular
    description: 'paper scenario: regular (§4.2) or singular (§4.3); selects config/<scenario>.yaml'
    choice: [{value: regular}, {value: singular}]
- arg:
    name: namespace
    default: ''
    description: ROS namespace of every node (relative topics follow it)
- arg:
    name: mode
    default: lockstep
    description: 'lockstep (deterministic, the simulator owns /clock) or realtime (wall-clock ticks)'
    choice: [{value: lockstep}, {value: realtime}]
- arg:
    name: supervisor
    default: 'true'
    description: 'start sm_speed_supervisor (case 4); false: the controller runs on its own (cases 1-3)'
- arg:
    name: saturation
    default: directional
    description: "the controller's saturation stage (case 1: none, 2: direct, 3 and 4: directional)"
    choice: [{value: none}, {value: direct}, {value: directional}]
- arg:
    name: path_speed_source
    default: $(if $(var supervisor) topic constant)
    description: "where the controller's lambda_dot comes from: topic (the supervisor) or constant (constant_path_speed)"
    choice: [{value: topic}, {value: constant}]
- arg:
    name: params_file
    default: $(find-pkg-share bringup_scripts)/config/no_overrides.yaml
    description: params file loaded last by every node, over the shipped configs and the arguments above
- arg:
    name: record
    default: 'true'
    description: start sm_record
- arg:
    name: bag
    default: bags/paper-$(var scenario)
    description: bag directory sm_record creates (must not exist or be empty)
- arg:
    name: record_topics
    default: 'joint_states:sensor_msgs/msg/JointState,joint_speed_desired:sensor_msgs/msg/JointState,joint_speed_saturated:sensor_msgs/msg/JointState,controller_state:sensor_msgs/msg/JointState,ee_pose:geometry_msgs/msg/PoseStamped,robot_markers:visualization_msgs/msg/MarkerArray,reference_markers:visualization_msgs/msg/MarkerArray,/clock:rosgraph_msgs/msg/Clock,path_speed:std_msgs/msg/Float64,supervisor_state:sensor_msgs/msg/JointState,/diagnostics:diagnostic_msgs/msg/DiagnosticArray'
    description: "sm_record's topics, NAME:TYPE[,NAME:TYPE...]"
- arg:
    name: record_depth
    default: '1000'
    description: "sm_record's queue depth per topic: what it can fall behind by before losing messages"
- arg:
    name: record_publish_time
    default: receive
    description: "sm_record's publish_time: receive (the wall clock when it takes a message; half the CPU per message) or source (the sender's timestamp, as Jazzy's rosbag2)"
    choice: [{value: receive}, {value: source}]
- arg:
    name: record_metadata
    default: 'sm_speed_supervisor.launch={"scenario": "$(var scenario)", "mode": "$(var mode)"}'
    description: an MCAP metadata record, NAME=JSON-object (sm_paper stores the run's configuration here)

- node:
    if: $(var record)
    pkg: sm_bag_transport
    exec: sm_record
    name: sm_record
    namespace: $(var namespace)
    output: screen
    args: --output $(var bag) --depth $(var record_depth) --topic $(var record_topics) --metadata $(var record_metadata)
    param:
    - name: use_sim_time
      value: $(equals $(var mode) lockstep)
    - name: wall_clock_origin
      value: $(equals $(var mode) lockstep)
    - name: publish_time
      value: $(var record_publish_time)

- node:
    pkg: puma_sim
    exec: puma_sim
    name: puma_sim
    namespace: $(var namespace)
    output: screen
    param:
    - from: $(find-pkg-share puma_sim)/config/$(var scenario).yaml
    - name: mode
      value: $(var mode)
    - from: $(var params_file)
    remap:
    - from: joint_speed_command
      to: joint_speed_saturated

- node:
    if: $(var supervisor)
    pkg: sm_speed_supervisor
    exec: sm_speed_supervisor
    name: sm_speed_supervisor
    namespace: $(var namespace)
    output: screen
    param:
    - from: $(find-pkg-share sm_speed_supervisor)/config/$(var scenario).yaml
    - name: mode
      value: $(var mode)
    - from: $(var params_file)

- node:
    pkg: kinematic_controller
    exec: kinematic_controller
    name: kinematic_controller
    namespace: $(var namespace)
    output: screen
    on_exit: shutdown
    param:
    - from: $(find-pkg-share kinematic_controller)/config/$(var scenario).yaml
    - name: mode
      value: $(var mode)
    - name: saturation
      value: $(var saturation)
    - name: path_speed_source
      value: $(var path_speed_source)
    - from: $(var params_file)
