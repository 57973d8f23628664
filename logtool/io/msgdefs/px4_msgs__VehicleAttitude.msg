# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint32 MESSAGE_VERSION = 0

uint64 timestamp         # time since system start (microseconds)
uint64 timestamp_sample  # the timestamp of the raw data (microseconds)

float32[4] q              # rotation FRD body -> NED world, w x y z (Hamilton)
float32[4] delta_q_reset
uint8 quat_reset_counter
