<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant discovery for this project's launches (scripts/env.sh points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless you set it, or FASTDDS_DEFAULT_PROFILES_FILE,
  yourself). Only rmw_fastrtps reads it; other middlewares ignore it.

  Why: a launch starts its processes within a second or two. With Fast DDS' defaults
  (5 initial announcements 100 ms apart, then one every 3 s) a participant that missed
  the others' first announcements waited for the next periodic one: in about one launch
  in three the launcher saw the plant 1.5-2.5 s late (the quick scenario, composed: start-up
  4.2-4.5 s instead of 1.7-2.8 s). Ten initial announcements over one second and one
  every 0.2 s afterwards removed that mode (docs/design.md, "Start-up"). The traffic is
  one small message per participant every 0.2 s.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="formation_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>200000000</nanosec></leaseAnnouncement>
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
