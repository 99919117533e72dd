"""ROS-agnostic cores of the simulated robots, the command mux and the safety layer (no rclpy)."""
