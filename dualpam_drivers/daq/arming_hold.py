"""Whether the control loops run or hold, from the DAQ driver's latched arming state (pure).

The real rig's driver publishes its arming state (`rig_safety.STATES`) on a latched topic.
While it is anything but ``armed`` the valves are vented, so the angle and pressures do not
follow the loops' commands: a loop that kept integrating would arm with its accumulator wound
to a limit (P_d at p_max on one side and p_min on the other) and jolt the plate.  So the loops
hold at their start (P_d at the start pressure, integrators and filters cleared) while the rig
is not armed, and start from there when it is: a bumpless start at every arming.  Until the
first state arrives they hold too, as they do for a state that is not one of
`rig_safety.STATES` (fail safe).  The simulated graph, whose driver has no arming, does not
use this at all (the loops' ``hold_while_disarmed`` is false there).
"""
from dualpam_drivers.daq.rig_safety import ARMED, STATES

__all__ = ['ArmingHold']


class ArmingHold:
    """The newest arming state a loop has seen, and whether it holds.

    Attributes
    ----------
    state : str or None
        The newest state received, None before the first.
    """

    def __init__(self) -> None:
        self.state: str | None = None

    @property
    def holding(self) -> bool:
        """True unless the newest state received is ``armed``."""
        return self.state != ARMED

    def update(self, state: str) -> str | None:
        """Take a new state from the driver; returns a problem (one line) for an unknown state,
        which then holds the loop like a disarmed rig, else None."""
        self.state = state
        if state not in STATES:
            return f'unknown arming state {state!r} (expected one of {list(STATES)}): holding'
        return None
