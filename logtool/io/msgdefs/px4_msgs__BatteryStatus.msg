# px4_msgs definition written for logtool from PX4's uORB message definition (PX4 v1.16 /
# main-branch layout, as published in PX4-Autopilot msg/ and the ROS2 px4_msgs package, which
# keeps the uORB field order). Older PX4 releases differ for some topics: a bag that embeds its
# own definitions uses those instead, and a layout that does not fit is skipped with an issue.

uint32 MESSAGE_VERSION = 0

uint64 timestamp          # time since system start (microseconds)
uint8 id

bool connected
float32 voltage_v         # [V], 0 if unknown
float32 current_a         # [A], -1 if unknown
float32 current_average_a
float32 discharged_mah
float32 remaining
float32 scale
float32 time_remaining_s
float32 temperature

uint8 priority

uint16 interface_error

float32[14] voltage_cell_v
float32 max_cell_voltage_delta

bool is_powering_off
bool is_required

uint8 MAX_INSTANCES = 4

uint8 warning
uint16 faults

float32 ocv_estimate
float32 ocv_estimate_filtered
float32 volt_based_soc_estimate
float32 voltage_prediction
float32 prediction_error
float32 estimation_covariance_norm

uint8 cell_count
uint8 source
uint16 capacity
uint16 cycle_count
uint16 average_time_to_empty
char[32] serial_number
uint16 manufacture_date
uint16 state_of_health
uint16 max_error

float32 design_capacity_wh
float32 full_charge_capacity_wh
float32 remaining_capacity_wh
uint16 over_discharge_count
float32 nominal_voltage

float32 internal_resistance_estimate
