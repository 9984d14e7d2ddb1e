# mav_msgs/Actuators (ethz-asl/mav_comm, used by RotorS).
std_msgs/Header header
float64[] angles
float64[] angular_velocities
float64[] normalized
