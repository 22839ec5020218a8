<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sm_bag_transport</name>
  <version>0.1.0</version>
  <description>Bags and live topics: the recorder node (sm_record) and the player node (sm_replay), rosbag2-compatible.</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sm_bag</exec_depend>
  <exec_depend>sm_runtime</exec_depend>

  <test_depend>sensor_msgs</test_depend>
  <test_depend>sm_launch</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
