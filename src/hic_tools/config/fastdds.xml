<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of hic's processes (scripts/env.sh points FASTRTPS_DEFAULT_PROFILES_FILE here unless it is
  already set). Two of Fast DDS's defaults are timed for networks of long-lived nodes, not for a system whose
  processes start and end together:
  - a reliable writer repeats its heartbeat every 3 s: a reader that has all samples acknowledges the last of
    them only at the next heartbeat, so a node waiting at exit until its last samples are acknowledged (what
    hic_common.node.flush_publishers does, so a recorder gets the last state) waited up to 3 s;
  - a participant announces itself every 3 s after its first five announcements: a process started later
    learnt of an earlier, quiet one (hic run's monitor) only at its next announcement.
  docs/install.md says what they cost and how to use the profile with a ROS install of your own.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="hic_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="hic_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
