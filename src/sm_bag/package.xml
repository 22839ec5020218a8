<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sm_bag</name>
  <version>0.1.0</version>
  <description>The rosbag2 bag format library: writes MCAP as rosbag2 does, reads any rosbag2 bag (through rosbags for sqlite3 and compressed ones), checks integrity and salvages damaged files; sm_info and sm_bag_recover. No rclpy.</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <!-- mcap (the format library) comes with mcap-ros2-support; it has no rosdep key of its own (docs/packaging.md). -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- rosbags reads sqlite3 and compressed bags (rosbags_io.py) and ros2idl schemas. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
