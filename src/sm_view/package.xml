<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sm_view</name>
  <version>0.1.0</version>
  <description>Looking at a run: Foxglove and PlotJuggler layouts and the live Foxglove view (sm_view).</description>
  <maintainer email="dev@sm-speed-supervisor.invalid">sm-speed-supervisor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sm_bag</exec_depend>
  <exec_depend>sm_runtime</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
