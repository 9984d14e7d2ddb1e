# px4_msgs/EscStatus (PX4 v1.14+): up to 8 ESC reports, the first esc_count are valid.
uint64 timestamp
uint8 CONNECTED_ESC_MAX = 8
uint16 counter
uint8 esc_count
uint8 esc_connectiontype
uint8 esc_online_flags
uint8 esc_armed_flags
px4_msgs/EscReport[8] esc
