# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
# Message for SET_ATTITUDE_TARGET
std_msgs/Header header

uint8 type_mask
uint8 IGNORE_ROLL_RATE = 1   # body_rate.x
uint8 IGNORE_PITCH_RATE = 2  # body_rate.y
uint8 IGNORE_YAW_RATE = 4    # body_rate.z
uint8 IGNORE_THRUST = 64
uint8 IGNORE_ATTITUDE = 128  # orientation field

geometry_msgs/Quaternion orientation
geometry_msgs/Vector3 body_rate
float32 thrust
