# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint64 timestamp          # time since system start (microseconds)
uint8 CONNECTED_ESC_MAX = 8

uint16 counter
uint16 motor_temperature_counter

uint8 esc_count           # number of connected ESCs
uint8 esc_connectiontype
uint8 esc_online_flags
uint8 esc_armed_flags

EscReport[8] esc
