# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint32 MESSAGE_VERSION = 0

uint64 timestamp       # time since system start (microseconds)

float32 roll           # roll rate setpoint, FRD [rad/s]
float32 pitch          # pitch rate setpoint, FRD [rad/s]
float32 yaw            # yaw rate setpoint, FRD [rad/s]

float32[3] thrust_body # normalised thrust command, body FRD [-1, 1]

bool reset_integral
