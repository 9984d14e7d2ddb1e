# px4_msgs/ActuatorMotors (PX4 v1.14+): normalised motor commands in [-1, 1]; NaN = disarmed.
uint64 timestamp
uint64 timestamp_sample
uint16 reversible_flags
uint8 NUM_CONTROLS = 12
float32[12] control
