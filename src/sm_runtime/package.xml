<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sm_runtime</name>
  <version>0.1.0</version>
  <description>The node runtime every process of the workspace runs on: start and stop (signals, rclpy's context, exit codes), the parameter spec and params-file checks, QoS, stamps and per-sample stream I/O, the start barrier, input checks and stale handling, the Fast DDS profiles.</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>joint_state_cdr</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
