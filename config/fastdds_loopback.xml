<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps_cpp, the workspace's RMW) for a one-host cell: env.sh points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless FOURPIN_DDS=network (a cell across hosts).
  - Transports: UDPv4 on 127.0.0.1 only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps
    discovery on loopback but would still bind every interface) and shared memory (same
    host, the fast path between the nodes); no built-in transports.
  - Liveliness: a participant announces itself every 0.3 s and is dropped 1.5 s after its
    last message (DDS default 20 s), so a crashed node leaves the ROS graph, and its
    services and actions stop looking ready, within ~1.5 s. Five announcements per lease
    keep a node on a loaded machine from being dropped while alive.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>fourpin_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>fourpin_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="fourpin_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>fourpin_udp_loopback</transport_id>
          <transport_id>fourpin_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>1</sec>
              <nanosec>500000000</nanosec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>300000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
