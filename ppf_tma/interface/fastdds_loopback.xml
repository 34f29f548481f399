<?xml version="1.0" encoding="UTF-8" ?>
<!--
  ppf_tma: Fast DDS 3.x profile that keeps DDS on this machine (loopback UDP and shared memory).

  Every process ppf_tma starts uses it (FASTDDS_DEFAULT_PROFILES_FILE, set by
  ppf_tma.launch.procs.ros_env, the Makefile and `ppf-tma bag play|record`); it is installed as
  share/ppf_tma/dds/fastdds_loopback.xml for `ros2 run` users:

    export FASTDDS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix ppf_tma)/share/ppf_tma/dds/fastdds_loopback.xml

  * transports: the built-in ones are replaced by a UDPv4 transport whose interface allowlist
    holds only 127.0.0.1 (its sockets are bound to 127.0.0.1, never to 0.0.0.0 or an external
    address) and the shared-memory transport (no sockets at all);
  * locators: discovery (metatraffic) is received on 127.0.0.1 only, with no multicast locator,
    and sent by unicast to the initial peer 127.0.0.1 (Fast DDS tries the ports of participant
    ids 0..maxInitialPeersRange-1 of the domain); user data gets the transports' default
    locators (shared memory, and UDP on 127.0.0.1), so local peers exchange data over shared
    memory as with Fast DDS's defaults.

  With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (which this project also sets), rmw_fastrtps
  9.3 adds its own SHM and unrestricted UDPv4 transports after these: see docs/dds.md,
  "What is left off loopback", for what that leaves bound outside loopback.  To open DDS to a
  network, use another profile (docs/dds.md, "Opening it to a network").
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>ppf_tma_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>ppf_tma_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="ppf_tma_loopback" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>ppf_tma_udp_loopback</transport_id>
          <transport_id>ppf_tma_shm</transport_id>
        </userTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
