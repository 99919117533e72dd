# The robot's end effector made or broke contact with something.

# stamp: time of the contact change. frame_id: frame of `position`.
std_msgs/Header header

uint8 KIND_MAKE=0
uint8 KIND_BREAK=1
uint8 kind

uint8 OBJECT_TARGET=0
uint8 OBJECT_NATURAL_ARM=1
uint8 OBJECT_OTHER=2
uint8 object_type
string object_id

geometry_msgs/Point position   # m, end-effector position at the change
