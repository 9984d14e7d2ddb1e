# Trajectory reference in the world frame (z up) (spinid simulator profile).
std_msgs/Header header
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
geometry_msgs/Vector3 acceleration
