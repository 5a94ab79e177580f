"""I/O between the ROS graph and the world: DAQ backends, the simulated DAQ link, MCAP record and replay."""
