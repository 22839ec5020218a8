<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for the graph's processes: every node of this workspace (ros_io.run_node) and the
  launcher's processes use this file unless FASTRTPS_DEFAULT_PROFILES_FILE or
  FASTDDS_DEFAULT_PROFILES_FILE is already set (docs/startup.md).

  A reliable writer repairs a lost sample, and its readers acknowledge what they have, when it next
  sends a heartbeat. Lock-step writers wait for those acknowledgements every few hundred samples,
  and a sample lost to a one-sided match at start-up is repaired only then; at Fast DDS's default
  period (3 s) the loop would stand still that long each time. Every 50 ms, it costs tens of ms per
  few hundred samples; the heartbeats cost nothing measurable next to the streams.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="sm_speed_supervisor_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
