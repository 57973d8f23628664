# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint64 timestamp                        # time since system start (microseconds)

int32 RELATIVE_TIMESTAMP_INVALID = 2147483647

float32[3] gyro_rad                     # average angular rate, FRD body frame [rad/s]
uint32 gyro_integral_dt                 # gyro sampling period [us]

int32 accelerometer_timestamp_relative  # timestamp + this = accelerometer timestamp [us]
float32[3] accelerometer_m_s2           # average specific force, FRD body frame [m/s^2]
uint32 accelerometer_integral_dt        # accelerometer sampling period [us]

uint8 CLIPPING_X = 1
uint8 CLIPPING_Y = 2
uint8 CLIPPING_Z = 4

uint8 accelerometer_clipping
uint8 gyro_clipping
uint8 accel_calibration_count
uint8 gyro_calibration_count
