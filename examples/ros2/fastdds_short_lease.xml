<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS for the robot's side of the gateway (the stand-in uses it too;
  FASTDDS_DEFAULT_PROFILES_FILE=examples/ros2/fastdds_short_lease.xml):

  * a participant that dies without saying goodbye (SIGKILL, a power cut) is dropped by
    the others when its lease runs out: 20 s by default. With this profile a node of the
    robot's graph is known gone within about 1.5 s, which is what the gateway in front
    (rgw serve backend ros2) needs to end its goals and mark the endpoints unavailable
    promptly. The lease is the dying node's own.
  * the shared-memory transport gets an 8 MiB segment instead of Fast DDS's 512 KiB: a
    sample larger than the writer's segment (a 640x480 rgb8 Image is 921,600 bytes) is
    not sent over shared memory, and best effort (the sensor data QoS of cameras) then
    lost nearly all of them on this machine: 4 of 150 images at 15 Hz between two rclpy
    processes, 149 of 150 with this segment (ros2/rmw_fastrtps#739). The segment is the
    writer's own: set it where the cameras are published. UDPv4 stays for discovery and
    for other hosts, as in Fast DDS's built-in transports.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>robot_gateway_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>robot_gateway_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="robot_gateway_short_lease" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>robot_gateway_shm</transport_id>
          <transport_id>robot_gateway_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>1</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
