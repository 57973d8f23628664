# Definition written for logtool from the public message package (field order as published),
# used only where a ROS2 bag carries no definition of its own. ROS1 bags embed theirs.
std_msgs/Header header

# Message should be expressed in the frame_id specified in the header.
geometry_msgs/Vector3 position      # [m]
geometry_msgs/Vector3 velocity      # [m/s]
geometry_msgs/Vector3 acceleration  # [m/s^2]
geometry_msgs/Vector3 jerk          # [m/s^3]
geometry_msgs/Vector3 snap          # [m/s^4]
float64 yaw                         # [rad]
float64 yaw_rate                    # [rad/s]
