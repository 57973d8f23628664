# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
std_msgs/Header header

mavros_msgs/ESCTelemetryItem[] esc_telemetry
