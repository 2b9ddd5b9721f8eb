<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant discovery for this project's launches (scripts/env.sh points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless you set it, or FASTDDS_DEFAULT_PROFILES_FILE,
  yourself). Only rmw_fastrtps reads it; other middlewares ignore it.

  Why: a launch starts its processes over a second or more. With Fast DDS' defaults
  (5 initial announcements 100 ms apart, then one every 3 s) a participant that missed
  the others' first announcements waited for the next periodic one: in about one launch
  in three the launcher saw the plant 1.5-2.5 s late (the quick scenario, composed: start-up
  4.2-4.5 s instead of 1.7-2.8 s). Each participant here announces itself 30 times 100 ms
  apart, so for the first 3 s of its life, which covers the launch, and then once a second
  (docs/design.md, "Start-up").

  Why once a second: every participant reads every other one's announcements, so their
  cost grows with the square of the processes. At one every 0.2 s (this file until
  2026-12-24) 31 idle processes (10 robots, one process per node) used 0.31-0.37 s of CPU
  a second doing nothing else; once a second 0.08 s, every 3 s 0.05 s. But a process that
  joins a running launch (a node restarted after a crash) waits for the others' next
  periodic announcement: a restarted node rejoined its chain 1.55 s after its death
  at 0.2 s, 2.35-2.58 s at 1 s and 4.3-4.5 s at 3 s.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="formation_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          <initialAnnouncements>
            <count>30</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
