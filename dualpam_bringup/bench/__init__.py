"""The ``dualpam bench`` subcommands: the protocol on the core, calibration evaluations, the node
graph in real time (with rclpy's floor and the graph's skeleton), the recorder, the rig path."""
