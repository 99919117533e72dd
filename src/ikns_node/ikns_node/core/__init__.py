"""ROS-agnostic core of the IKNS / EKNS decoder (seed 000, section 4); no rclpy here."""
