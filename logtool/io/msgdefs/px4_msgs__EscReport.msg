# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint64 timestamp           # time since system start (microseconds)
uint32 esc_errorcount
int32 esc_rpm              # motor RPM, negative for reverse rotation [rpm]
float32 esc_voltage        # [V]
float32 esc_current        # [A]
float32 esc_temperature    # [degC]
float32 motor_temperature  # [degC]
uint8 esc_address
uint8 esc_cmdcount
uint8 esc_state
uint8 actuator_function

uint8 ACTUATOR_FUNCTION_MOTOR1 = 101

uint16 failures
int8 esc_power             # applied power 0-100 [%]
