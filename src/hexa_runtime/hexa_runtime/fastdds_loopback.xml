<?xml version="1.0" encoding="UTF-8" ?>
<!-- hexa's DDS profile (Fast DDS): every socket on the loopback interface, discovery by
     multicast on lo only. Installed with hexa_runtime and used by every hexa entry point
     unless HEXA_DDS=network (docs/interfaces.md, "DDS on this machine only"). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hexa_loopback_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>hexa_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="hexa_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>hexa_shm</transport_id>
        <transport_id>hexa_loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
