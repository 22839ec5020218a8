<?xml version="1.0" encoding="UTF-8"?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="sm-speed-supervisor" containers="1">
   <Container>
    <DockSplitter orientation="-" count="7">
      <DockArea name="path speed lambda_dot (1/s)">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/path_speed/data"/>
        <curve name="/controller_state/lambda_dot/position"/>
       </plot>
      </DockArea>
      <DockArea name="supervisor: f_SM and u (1)">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/supervisor_state/f_sm/position"/>
        <curve name="/supervisor_state/u/position"/>
       </plot>
      </DockArea>
      <DockArea name="sigma = q_dot_ds - q_dot_d (rad/s)">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/supervisor_state/sigma/joint_1/position"/>
        <curve name="/supervisor_state/sigma/joint_2/position"/>
        <curve name="/supervisor_state/sigma/joint_3/position"/>
        <curve name="/supervisor_state/sigma/joint_4/position"/>
        <curve name="/supervisor_state/sigma/joint_5/position"/>
        <curve name="/supervisor_state/sigma/joint_6/position"/>
       </plot>
      </DockArea>
      <DockArea name="saturated joint speeds q_dot_ds (rad/s)">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/joint_speed_saturated/joint_1/velocity"/>
        <curve name="/joint_speed_saturated/joint_2/velocity"/>
        <curve name="/joint_speed_saturated/joint_3/velocity"/>
        <curve name="/joint_speed_saturated/joint_4/velocity"/>
        <curve name="/joint_speed_saturated/joint_5/velocity"/>
        <curve name="/joint_speed_saturated/joint_6/velocity"/>
       </plot>
      </DockArea>
      <DockArea name="desired joint speeds q_dot_d (rad/s)">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/joint_speed_desired/joint_1/velocity"/>
        <curve name="/joint_speed_desired/joint_2/velocity"/>
        <curve name="/joint_speed_desired/joint_3/velocity"/>
        <curve name="/joint_speed_desired/joint_4/velocity"/>
        <curve name="/joint_speed_desired/joint_5/velocity"/>
        <curve name="/joint_speed_desired/joint_6/velocity"/>
       </plot>
      </DockArea>
      <DockArea name="path error e_p (m, rad)">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/controller_state/e_x/position"/>
        <curve name="/controller_state/e_y/position"/>
        <curve name="/controller_state/e_z/position"/>
        <curve name="/controller_state/e_alpha/position"/>
        <curve name="/controller_state/e_beta/position"/>
        <curve name="/controller_state/e_gamma/position"/>
       </plot>
      </DockArea>
      <DockArea name="path parameter lambda and directionality factor f_dir">
       <plot mode="TimeSeries" style="Lines">
        <curve name="/controller_state/lambda/position"/>
        <curve name="/controller_state/f_dir/position"/>
       </plot>
      </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
</root>
