# sm_speed_supervisor alone, beside a controller of your own: remap its two inputs and its output
# to your topics and give it your params file (sample_time = your controller's, a_f, lambda_dot_d).
#
#   sm_launch sm_speed_supervisor supervisor.launch.yaml namespace:=/arm params_file:=my.yaml \
#       desired_topic:=qd_desired saturated_topic:=qd_clipped path_speed_topic:=lambda_rate
#   ros2 launch sm_speed_supervisor supervisor.launch.yaml namespace:=/arm params_file:=my.yaml ...
#
# Key the params file "/**/sm_speed_supervisor:" so that it matches the node in any namespace.
# executable:=sm_speed_supervisor_managed starts the lifecycle variant (unconfigured until a manager
# configures and activates it through ~/change_state; docs/override.md#the-managed-node).
launch:
- arg:
    name: executable
    default: sm_speed_supervisor
    choice: [{value: sm_speed_supervisor}, {value: sm_speed_supervisor_managed}]
    description: "sm_speed_supervisor, or sm_speed_supervisor_managed: the managed (lifecycle) node"
- arg:
    name: namespace
    default: ''
    description: ROS namespace of the supervisor (its relative topics follow it)
- arg:
    name: params_file
    default: $(find-pkg-share sm_speed_supervisor)/config/regular.yaml
    description: "the supervisor's parameters (default: the paper's regular scenario, case 4)"
- arg:
    name: desired_topic
    default: joint_speed_desired
    description: "input: the controller's desired joint speeds q_dot_d (sensor_msgs/JointState, velocity)"
- arg:
    name: saturated_topic
    default: joint_speed_saturated
    description: 'input: the saturated joint speeds q_dot_ds the robot gets (sensor_msgs/JointState, velocity)'
- arg:
    name: path_speed_topic
    default: path_speed
    description: 'output: the path speed lambda_dot for the controller (std_msgs/Float64)'
- arg:
    name: path_speed_stamped_topic
    default: path_speed_stamped
    description: "output: the same, stamped with the pair it answers (sensor_msgs/JointState, velocity [lambda_dot])"

- node:
    pkg: sm_speed_supervisor
    exec: $(var executable)
    name: sm_speed_supervisor
    namespace: $(var namespace)
    output: screen
    param:
    - from: $(var params_file)
    remap:
    - from: joint_speed_desired
      to: $(var desired_topic)
    - from: joint_speed_saturated
      to: $(var saturated_topic)
    - from: path_speed
      to: $(var path_speed_topic)
    - from: path_speed_stamped
      to: $(var path_speed_stamped_topic)
