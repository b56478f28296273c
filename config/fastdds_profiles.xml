<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of skirt_ros's processes (skirt_node, virtual_engine).

  The same two transports as Fast DDS's built-in default, shared memory for peers on
  this host and UDPv4 for the others, with a deeper shared-memory port. A best-effort
  sample that finds the reader's port full is dropped; the default port of 512 samples
  is 43 ms of the 12,000 samples a second that 1 deg samples at 1000 rpm make on the two
  input topics, so a receive thread held off the CPU for longer lost inputs (skirt demo
  under load). 16384 samples hold 1.4 s, beyond the node's input history
  (input_queue_size). The segment holds the samples a process writes until its readers
  take them.

  The health check: a writer marks a reader's port broken when the reader has not moved
  for healthy_check_timeout_ms, and the reader, once it runs again, replaces the port by
  an empty one: the whole backlog is lost. Fast DDS's default of 1 s undid the deep port
  for a node held off the CPU for about 1 s (CI stop 23: 1587 of 3601 samples a topic
  lost). 5 s keeps the backlog of any stall the port can hold (16384 samples are 1.4 s
  at 1000 rpm, 5.5 s at rate factor 0.25). The price: a port left behind by a process
  that crashed delays the one that next opens it by up to 5 s, once.

  Used when the environment names no profile file of its own
  (FASTRTPS_DEFAULT_PROFILES_FILE, FASTDDS_DEFAULT_PROFILES_FILE); see README
  "Input transport".
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>skirt_shm</transport_id>
      <type>SHM</type>
      <segment_size>8388608</segment_size>
      <port_queue_capacity>16384</port_queue_capacity>
      <healthy_check_timeout_ms>5000</healthy_check_timeout_ms>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>skirt_udpv4</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="skirt_ros_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>skirt_shm</transport_id>
        <transport_id>skirt_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
