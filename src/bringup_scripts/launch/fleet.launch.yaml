# A fleet: up to three paper graphs (§4, case 4: simulator, supervisor, controller and an optional
# sm_record) in the namespaces /robot_1 ... /robot_N on one ROS domain, each robot its own scenario
# and params file, each recorded to its own bag <bag>/robot_<i>.
#
#   sm_launch bringup_scripts fleet.launch.yaml robots:=3 bag:=out/fleet-bags
#   ros2 launch bringup_scripts fleet.launch.yaml robots:=3 bag:=out/fleet-bags
#
# Each robot's simulator owns its own clock: /clock is remapped to <robot>/clock for the simulator
# and the recorder (which uses sim time in lock-step), so no robot's bag sees another robot's time.
# /diagnostics stays absolute: every bag has every supervisor's status, each named after its node.
# Each controller exits at the end of its path; the other processes run until Ctrl-C (sm_fleet
# stops each robot's processes when its controller is done). Every robot is the same graph: its
# nodes are written once (the YAML anchor robot_graph) and repeated with the robot's let values.
# See docs/fleet.md.
launch:
- arg:
    name: robots
    default: '3'
    description: 'how many robots: robot_1 ... robot_N'
    choice: [{value: '1'}, {value: '2'}, {value: '3'}]
- arg:
    name: mode
    default: lockstep
    description: 'lockstep (deterministic, each simulator owns its robot clock) or realtime (wall-clock ticks)'
    choice: [{value: lockstep}, {value: realtime}]
- arg:
    name: record
    default: 'true'
    description: start one sm_record per robot
- arg:
    name: bag
    default: bags/fleet
    description: directory of the bags, one per robot (<bag>/robot_<i>, each must not exist or be empty)
- arg:
    name: record_topics
    default: 'joint_states:sensor_msgs/msg/JointState,joint_speed_desired:sensor_msgs/msg/JointState,joint_speed_saturated:sensor_msgs/msg/JointState,controller_state:sensor_msgs/msg/JointState,ee_pose:geometry_msgs/msg/PoseStamped,robot_markers:visualization_msgs/msg/MarkerArray,reference_markers:visualization_msgs/msg/MarkerArray,/clock:rosgraph_msgs/msg/Clock,path_speed:std_msgs/msg/Float64,supervisor_state:sensor_msgs/msg/JointState,/diagnostics:diagnostic_msgs/msg/DiagnosticArray'
    description: "each sm_record's topics, NAME:TYPE[,NAME:TYPE...] (relative ones in the robot's namespace)"
- arg:
    name: record_depth
    default: '1000'
    description: "sm_record's queue depth per topic: what it can fall behind by before losing messages"
- arg:
    name: record_publish_time
    default: receive
    description: "sm_record's publish_time: receive or source (as in paper.launch.yaml)"
    choice: [{value: receive}, {value: source}]
- arg:
    name: robot_1_scenario
    default: regular
    description: "robot_1's paper scenario: regular (§4.2) or singular (§4.3); selects config/<scenario>.yaml"
    choice: [{value: regular}, {value: singular}]
- arg:
    name: robot_1_params_file
    default: $(find-pkg-share bringup_scripts)/config/no_overrides.yaml
    description: params file loaded last by robot_1's nodes, over the shipped configs
- arg:
    name: robot_1_metadata
    default: 'sm_speed_supervisor.launch={"scenario": "$(var robot_1_scenario)", "mode": "$(var mode)", "robot": "robot_1"}'
    description: "an MCAP metadata record in robot_1's bag, NAME=JSON-object"
- arg:
    name: robot_2_scenario
    default: singular
    description: "robot_2's paper scenario: regular (§4.2) or singular (§4.3); selects config/<scenario>.yaml"
    choice: [{value: regular}, {value: singular}]
- arg:
    name: robot_2_params_file
    default: $(find-pkg-share bringup_scripts)/config/no_overrides.yaml
    description: params file loaded last by robot_2's nodes, over the shipped configs
- arg:
    name: robot_2_metadata
    default: 'sm_speed_supervisor.launch={"scenario": "$(var robot_2_scenario)", "mode": "$(var mode)", "robot": "robot_2"}'
    description: "an MCAP metadata record in robot_2's bag, NAME=JSON-object"
- arg:
    name: robot_3_scenario
    default: regular
    description: "robot_3's paper scenario: regular (§4.2) or singular (§4.3); selects config/<scenario>.yaml"
    choice: [{value: regular}, {value: singular}]
- arg:
    name: robot_3_params_file
    default: $(find-pkg-share bringup_scripts)/config/no_overrides.yaml
    description: params file loaded last by robot_3's nodes, over the shipped configs
- arg:
    name: robot_3_metadata
    default: 'sm_speed_supervisor.launch={"scenario": "$(var robot_3_scenario)", "mode": "$(var mode)", "robot": "robot_3"}'
    description: "an MCAP metadata record in robot_3's bag, NAME=JSON-object"

- group:
    children:
    - let: {name: robot, value: robot_1}
    - let: {name: scenario, value: $(var robot_1_scenario)}
    - let: {name: params_file, value: $(var robot_1_params_file)}
    - let: {name: metadata, value: $(var robot_1_metadata)}
    - group:
        children: &robot_graph
        - node:
            if: $(var record)
            pkg: sm_bag_transport
            exec: sm_record
            exec_name: $(var robot).sm_record
            name: sm_record
            namespace: $(var robot)
            output: screen
            args: --output $(var bag)/$(var robot) --depth $(var record_depth) --topic $(var record_topics) --metadata $(var metadata)
            param:
            - name: use_sim_time
              value: $(equals $(var mode) lockstep)
            - name: wall_clock_origin
              value: $(equals $(var mode) lockstep)
            - name: publish_time
              value: $(var record_publish_time)
            remap:
            - from: /clock
              to: clock
        - node:
            pkg: puma_sim
            exec: puma_sim
            exec_name: $(var robot).puma_sim
            name: puma_sim
            namespace: $(var robot)
            output: screen
            param:
            - from: $(find-pkg-share puma_sim)/config/$(var scenario).yaml
            - name: mode
              value: $(var mode)
            - from: $(var params_file)
            remap:
            - from: joint_speed_command
              to: joint_speed_saturated
            - from: /clock
              to: clock
        - node:
            pkg: sm_speed_supervisor
            exec: sm_speed_supervisor
            exec_name: $(var robot).sm_speed_supervisor
            name: sm_speed_supervisor
            namespace: $(var robot)
            output: screen
            param:
            - from: $(find-pkg-share sm_speed_supervisor)/config/$(var scenario).yaml
            - name: mode
              value: $(var mode)
            - from: $(var params_file)
        - node:
            pkg: kinematic_controller
            exec: kinematic_controller
            exec_name: $(var robot).kinematic_controller
            name: kinematic_controller
            namespace: $(var robot)
            output: screen
            param:
            - from: $(find-pkg-share kinematic_controller)/config/$(var scenario).yaml
            - name: mode
              value: $(var mode)
            - from: $(var params_file)

- group:
    unless: $(equals $(var robots) 1)
    children:
    - let: {name: robot, value: robot_2}
    - let: {name: scenario, value: $(var robot_2_scenario)}
    - let: {name: params_file, value: $(var robot_2_params_file)}
    - let: {name: metadata, value: $(var robot_2_metadata)}
    - group:
        children: *robot_graph

- group:
    if: $(equals $(var robots) 3)
    children:
    - let: {name: robot, value: robot_3}
    - let: {name: scenario, value: $(var robot_3_scenario)}
    - let: {name: params_file, value: $(var robot_3_params_file)}
    - let: {name: metadata, value: $(var robot_3_metadata)}
    - group:
        children: *robot_graph
