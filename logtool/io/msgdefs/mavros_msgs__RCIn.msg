# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
# RAW RC input state
std_msgs/Header header
uint8 rssi
uint16[] channels
