# px4_msgs/VehicleAngularVelocity (PX4 v1.14+): bias-corrected body rates, FRD frame.
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
float32[3] xyz_derivative
