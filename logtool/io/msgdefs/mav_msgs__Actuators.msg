# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
std_msgs/Header header

float64[] angles              # Angle of rotor [rad]
float64[] angular_velocities  # Rotor angular velocity [rad/s]
float64[] normalized          # Normalized command [-1, 1]
