# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
# APM ESC telemetry (ESC_TELEMETRY_1_TO_4)
std_msgs/Header header

float32 temperature   # deg C
float32 voltage       # V
float32 current       # A
float32 totalcurrent  # Ah
int32 rpm             # 1/min
uint16 count          # count of messages
