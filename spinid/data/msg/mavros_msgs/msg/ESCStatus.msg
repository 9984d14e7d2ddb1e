# mavros_msgs/ESCStatus (mavros, MAVLink ESC_STATUS): one item per ESC, in ESC index order.
std_msgs/Header header
mavros_msgs/ESCStatusItem[] esc_status
