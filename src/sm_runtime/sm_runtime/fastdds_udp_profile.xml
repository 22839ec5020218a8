<?xml version="1.0" encoding="UTF-8"?>
<!--
  The graph's processes on hosts apart (docs/hosts.md): DDS over UDPv4 only, no shared memory.

  Fast DDS's built-in transports include shared memory, which two processes take whenever they
  see the same /dev/shm: on one machine split into network namespaces that would bypass the network
  under test, and a real split gains nothing from it. useBuiltinTransports=false with one UDPv4
  transport leaves UDP alone; data sharing (also /dev/shm) is off on every writer and reader.
  Use it with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or ROS_STATIC_PEERS): with LOCALHOST,
  rmw_fastrtps sets transports of its own and ignores these.

  The writer heartbeat is that of fastdds_profile.xml (50 ms; why: there).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>sm_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="sm_speed_supervisor_udp_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>sm_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="sm_speed_supervisor_udp_writer" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="sm_speed_supervisor_udp_reader" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
