"""Control laws, reference trajectories and scoring for the dual-PAM actuator (no rclpy)."""
