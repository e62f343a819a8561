<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The writer timing of the virtual_gyro process (quat_ref_node/nodes/writer_timing.py): a
  reliable writer asks for acknowledgements every 5 ms, not every 3 s, and repairs a lost
  message at once, not after 5 ms. Only times are set: every QoS policy stays the node's.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="quat_ref_node_writer_timing" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>5000000</nanosec>
        </heartbeatPeriod>
        <nackResponseDelay>
          <sec>0</sec>
          <nanosec>0</nanosec>
        </nackResponseDelay>
      </times>
    </data_writer>
  </profiles>
</dds>
