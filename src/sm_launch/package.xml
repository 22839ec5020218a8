<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sm_launch</name>
  <version>0.1.0</version>
  <description>The launcher: YAML launch files (a subset of ros2 launch), processes with death reports and /dev/shm cleanup, ROS domain allocation; sm_launch.</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sm_bag</exec_depend>
  <exec_depend>sm_runtime</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
