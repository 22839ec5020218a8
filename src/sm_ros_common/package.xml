<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sm_ros_common</name>
  <version>0.1.0</version>
  <description>Robot-side helpers of the workspace's simulator and controller (markers of the arm and the path, an own-schedule spin); the supervisor does not use them.</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sm_runtime</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
