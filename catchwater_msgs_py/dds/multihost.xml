<?xml version="1.0" encoding="UTF-8" ?>
<!-- Catchwater multi-host Fast DDS profile (opt-in: the multi-host flag or
     CATCHWATER_DDS_PROFILE=multihost). Same as loopback.xml but UDPv4 on every
     interface, so players on other machines of the same network can join, and
     4 MiB UDP socket buffers (send and receive): between hosts there is no shared
     memory, and 320 KB clouds at 30 Hz lose 20-24 % with the kernel's default
     buffers, none with these. Linux grants at most net.core.rmem_max/wmem_max;
     every Catchwater process warns at start when those are lower. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>catchwater_shm</transport_id>
        <type>SHM</type>
        <segment_size>33554432</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>catchwater_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <!-- With static peers (ROS_STATIC_PEERS), announce to the ports of the first
             16 participants on each peer host (Fast DDS's default is 4: a game host
             runs more processes than that). -->
        <maxInitialPeersRange>16</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="catchwater_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>catchwater_shm</transport_id>
          <transport_id>catchwater_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>4</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
            <initialAnnouncements>
              <count>10</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <!-- As in loopback.xml: reliable writers heartbeat every 100 ms, so a lost sample is asked for again soon. -->
    <data_writer profile_name="catchwater_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
