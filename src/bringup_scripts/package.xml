<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bringup_scripts</name>
  <version>0.1.0</version>
  <description>The paper experiments (sm_paper, sm_analyze, sm_fleet): the batch engine, runs of the real graph, Table 1 and figures from bags; the launch files and configs that start the graph.</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>kinematic_controller</exec_depend>
  <exec_depend>puma_description</exec_depend>
  <exec_depend>puma_sim</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>sm_bag</exec_depend>
  <exec_depend>sm_launch</exec_depend>
  <exec_depend>sm_runtime</exec_depend>
  <exec_depend>sm_speed_supervisor</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
