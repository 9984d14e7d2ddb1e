# mavros_msgs/ESCStatusItem: telemetry of one ESC; rpm is the motor speed in revolutions/min.
std_msgs/Header header
int32 rpm
float32 voltage
float32 current
