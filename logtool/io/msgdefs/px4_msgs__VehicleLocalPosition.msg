# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint32 MESSAGE_VERSION = 1

uint64 timestamp          # time since system start (microseconds)
uint64 timestamp_sample   # the timestamp of the raw data (microseconds)

bool xy_valid
bool z_valid
bool v_xy_valid
bool v_z_valid

float32 x                 # North position, NED [m]
float32 y                 # East position, NED [m]
float32 z                 # Down position, NED [m]

float32[2] delta_xy
uint8 xy_reset_counter
float32 delta_z
uint8 z_reset_counter

float32 vx                # North velocity, NED [m/s]
float32 vy                # East velocity, NED [m/s]
float32 vz                # Down velocity, NED [m/s]
float32 z_deriv

float32[2] delta_vxy
uint8 vxy_reset_counter
float32 delta_vz
uint8 vz_reset_counter

float32 ax
float32 ay
float32 az

float32 heading
float32 heading_var
float32 unaided_heading
float32 delta_heading
uint8 heading_reset_counter
bool heading_good_for_control

float32 tilt_var

bool xy_global
bool z_global
uint64 ref_timestamp
float64 ref_lat
float64 ref_lon
float32 ref_alt

bool dist_bottom_valid
float32 dist_bottom
float32 dist_bottom_var

float32 delta_dist_bottom
uint8 dist_bottom_reset_counter

uint8 dist_bottom_sensor_bitfield

float32 eph
float32 epv
float32 evh
float32 evv

bool dead_reckoning

float32 vxy_max
float32 vz_max
float32 hagl_min
float32 hagl_max_z
float32 hagl_max_xy
