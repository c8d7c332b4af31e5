<?xml version="1.0" encoding="UTF-8" ?>
<!-- Catchwater default Fast DDS profile: this machine only.
     - shared memory with a 32 MiB segment: a 100k-point cloud (1.6 MB) at 30 Hz
       drops 69 % with the stock 512 KiB segment and none with this one;
     - UDPv4 restricted to 127.0.0.1: nothing leaves the machine;
     - participant announcements every 250 ms and a 4 s lease: late joiners and
       restarted nodes are discovered in ~0.3 s, a killed peer is dropped in ~4 s;
     - reliable writers heartbeat every 100 ms (Fast DDS: 3 s): a reader that missed a
       sample (one sent before the reader had matched its writer, say) asks for it again
       only at the writer's next heartbeat; with 3 s, a node restarted in the rain got its
       first latched World, or was first heard, 0.3-3.3 s after it was killed, with 100 ms
       0.4-2.6 s (tests/test_up_restarts.py, 2-core machine). -->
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
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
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
    <data_writer profile_name="catchwater_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
