<?xml version="1.0" encoding="UTF-8" ?>
<!-- Localhost-only Fast DDS profile (Fast DDS 2.14, ROS 2 Jazzy's rmw_fastrtps_cpp).
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST alone stops multicast discovery, but Fast DDS still
     binds its UDP sockets on 0.0.0.0 and the external interfaces. This profile replaces the
     built-in transports by shared memory (no sockets; same-host data) and one UDPv4 transport
     whitelisted to the loopback interface (discovery, and data where shared memory can't be used),
     so every socket a participant opens is bound to 127.0.0.1.
     Use: export FASTDDS_DEFAULT_PROFILES_FILE=<this file> (make run, the launch files' argument
     dds_profile, the tests and .ci/run do). docs/hardening.md. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>flutter_sim_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>flutter_sim_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="flutter_sim_localhost_only" is_default_profile="true">
    <rtps>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <defaultUnicastLocatorList>
        <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
      </defaultUnicastLocatorList>
      <userTransports>
        <transport_id>flutter_sim_shm</transport_id>
        <transport_id>flutter_sim_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
