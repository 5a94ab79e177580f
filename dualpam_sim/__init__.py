"""Physics of the dual-PAM actuator (pure numpy) and the simulated-plant node."""
