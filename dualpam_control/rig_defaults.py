"""Defaults for what the paper leaves unstated: start pressures, pressure limits, valve centre.

SPEC section 3 makes these parameters with documented defaults. They are chosen together with
the simulated plant (`dualpam_sim.params`) so that, vented, the actuator rests straight and the
cascade starts from an equilibrium. Pressures in kPa gauge, voltages in V.
"""

#: Valve command at which the MPYE-5 spool is centred (ports closed), V.
VALVE_CENTRE_V = 5.0
#: Valve command range of the AO board and the MPYE-5 input, V.
VALVE_MIN_V = 0.0
VALVE_MAX_V = 10.0
#: Pressure reference at start, kPa gauge.
P_START_A_KPA = 0.0
P_START_B_KPA = 0.0
#: Pressure reference limits, kPa gauge (hardware protection: read-only at run time).
P_MIN_KPA = 0.0
P_MAX_KPA = 700.0
#: Sample period of the whole loop, s (500 Hz, SPEC section 1).
SAMPLE_PERIOD_S = 0.002
