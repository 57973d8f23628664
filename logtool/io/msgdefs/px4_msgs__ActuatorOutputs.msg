# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint64 timestamp      # time since system start (microseconds)
uint8 NUM_ACTUATOR_OUTPUTS = 16
uint8 NUM_ACTUATOR_OUTPUT_GROUPS = 4

uint32 noutputs       # valid outputs
float32[16] output    # output data, in natural output units (PWM [us])
