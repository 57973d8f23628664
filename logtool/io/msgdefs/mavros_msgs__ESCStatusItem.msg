# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
# ESC_STATUS (https://mavlink.io/en/messages/common.html#ESC_STATUS)
std_msgs/Header header

int32 rpm
float32 voltage
float32 current
