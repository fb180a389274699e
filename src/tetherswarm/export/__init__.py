"""Plans and runs for real robots and their tools: waypoint CSVs and ROS 2 bags."""
