"""The demo's cell: its scenario and tables (no ROS), and the node processes it starts."""
