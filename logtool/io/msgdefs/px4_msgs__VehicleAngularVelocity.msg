# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint32 MESSAGE_VERSION = 0

uint64 timestamp          # time since system start (microseconds)
uint64 timestamp_sample   # timestamp of the data sample (microseconds)

float32[3] xyz            # bias-corrected angular velocity, FRD body frame [rad/s]
float32[3] xyz_derivative # angular acceleration, FRD body frame [rad/s^2]
