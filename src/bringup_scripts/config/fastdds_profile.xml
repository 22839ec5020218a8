<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for the graph's processes (the launcher sets FASTRTPS_DEFAULT_PROFILES_FILE to this
  file unless it is already set; see docs/startup.md).

  A reliable writer repairs a lost sample when it next sends a heartbeat. Fast DDS's default period is
  3 s, and matching is one-sided: a reader that has not yet matched the writer drops what arrives
  first. In lock-step nothing else comes until that sample does, so one such loss at start-up held
  the whole loop for 3 s. Every 50 ms, a loss costs at most 50 ms; the heartbeats cost nothing
  measurable next to the streams.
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
