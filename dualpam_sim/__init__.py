"""Simulation: the twin of the actuator (layer 3: may import drivers and control).

Pure: physics (the plant model), experiments (closed loop on the core, paper protocol, demo,
characterisation), calibration (fitting the twin), tuning (the law's parameters on the twin),
rig_emulator (the fake DAQ board and angle sensor), tools (what their commands share).  ROS:
nodes (the plant node).
"""
