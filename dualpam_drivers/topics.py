"""The names the node graph shares: topics, the two sides, channel and gain names (pure).

`dualpam_drivers.ros.wire` adds QoS and message constructors; pure code (node configs, tools)
takes the names from here without rclpy.
"""

__all__ = ['AI_CHANNELS', 'ANALOG_INPUTS', 'ANALOG_OUTPUTS', 'AO_CHANNELS', 'ARMING_STATE',
           'CLOCK', 'DRIVER_ARMING_STATE', 'GAIN', 'GAIN_NAMES', 'JOINT_STATES', 'PRESSURE',
           'PRESSURE_REFERENCE', 'REFERENCE', 'SIDES', 'VALVE_COMMAND', 'namespace', 'side_topic']

#: Simulated DAQ link, plant -> driver: AI volts [angle sensor, pressure sensor A, B].
ANALOG_INPUTS = '/plant/analog_inputs'
#: Simulated DAQ link, driver -> plant: AO volts [valve A, valve B].
ANALOG_OUTPUTS = '/plant/analog_outputs'
#: Measured bending angle, rad (JointState, one joint).
JOINT_STATES = '/joint_states'
#: Reference bending angle theta_d, rad (JointState, one joint), one per sample.
REFERENCE = '/reference'
#: Per-PAM topics, relative to the namespace ``pam_a`` / ``pam_b``.
PRESSURE = 'pressure'                      #: measured pressure, Pa absolute
PRESSURE_REFERENCE = 'pressure_reference'  #: P_d, Pa absolute
VALVE_COMMAND = 'valve_command'            #: valve voltage, V
GAIN = 'kp'                                #: K_P(k) in Pa/rad and K_P(k)/K_P(0)
#: The real rig's arming state (std_msgs/String: disarmed, armed, tripped or estop; latched,
#: transient-local), relative to the DAQ driver (``/daq_driver/arming_state``).
ARMING_STATE = '~/arming_state'
#: The same topic by its absolute name, as the control loops subscribe to it.
DRIVER_ARMING_STATE = '/daq_driver/arming_state'
#: Lockstep simulated time.
CLOCK = '/clock'

#: The two PAMs: side name -> namespace.
SIDES = ('a', 'b')
AI_CHANNELS = ('angle_sensor', 'pressure_sensor_a', 'pressure_sensor_b')
AO_CHANNELS = ('valve_a', 'valve_b')
GAIN_NAMES = ('kp_pa_per_rad', 'kp_amplification')


def namespace(side: str) -> str:
    """ROS namespace of PAM `side` ('a' or 'b')."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return f'/pam_{side}'


def side_topic(side: str, name: str) -> str:
    """Absolute name of per-PAM topic `name` for `side`."""
    return f'{namespace(side)}/{name}'
