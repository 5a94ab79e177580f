"""Bags: rosbag2-compatible MCAP directories written and read in pure Python (no rclpy).

`writer` (with `mcap_summary`, the summary kept current after every chunk) and `reader`;
`definitions` reads message definitions and type hashes from the installed interface files.
The recorder's policies: `record_options` (its parameters), `topic_selection` (what it
records), `qos_choice` (how it subscribes), `parameter_snapshot` (which nodes' parameters go
into ``custom_data``).  Deserializing messages needs rclpy: `dualpam_drivers.ros.bag_messages`.
"""
