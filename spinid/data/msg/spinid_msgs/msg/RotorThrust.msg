# Per-rotor thrust [N], rotor order of the airframe file (spinid simulator profile).
std_msgs/Header header
float64[] thrust
