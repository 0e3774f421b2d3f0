<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS: a participant that dies without saying goodbye (SIGKILL, a power cut) is
  dropped by the others when its lease runs out: 20 s by default. With this profile
  (FASTDDS_DEFAULT_PROFILES_FILE=examples/ros2/fastdds_short_lease.xml) a node of the
  robot's graph is known gone within about 1.5 s, which is what the gateway in front
  (rgw serve backend ros2) needs to end its goals and mark the endpoints unavailable
  promptly. Set it on the robot's side: the lease is the dying node's own.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="robot_gateway_short_lease" is_default_profile="true">
      <rtps>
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
