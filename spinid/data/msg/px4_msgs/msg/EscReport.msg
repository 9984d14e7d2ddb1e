# px4_msgs/EscReport (PX4 v1.14+): telemetry of one ESC; esc_rpm in revolutions/min.
uint64 timestamp
uint32 esc_errorcount
int32 esc_rpm
float32 esc_voltage
float32 esc_current
float32 esc_temperature
uint8 esc_address
uint8 esc_cmdcount
uint8 esc_state
uint8 actuator_function
uint16 failures
int8 esc_power
