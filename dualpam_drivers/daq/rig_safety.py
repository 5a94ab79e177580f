"""Arming and trips of the real rig (pure): when the valves may follow the controller.

States (`RigSafety.state`):

- ``disarmed``: the start.  The valves are held at the read-only ``safe_v``;
- ``armed``: after `RigSafety.arm`, granted only when the newest sample has every sensor in
  range (`RigSafety.problem` is None) and no board fault is latched.  Only now do the valves
  follow the controller (`RigSafety.live`);
- ``tripped``: a trip vented the rig and latched, with its reason, until re-armed;
- ``estop``: `RigSafety.estop` vented and latched until re-armed.

Sample checks (`RigSafety.check`, every sample): a pressure sensor outside 1-5 V by more than
``sensor_margin_v`` (``pressure_sensor``: broken wire, no supply), a PAM above ``p_trip_kpa``
(``overpressure``), the angle outside ``angle_trip_min_deg``..``angle_trip_max_deg``
(``angle_range``) or no new angle sample for ``angle_stale_samples`` samples
(``angle_stale``).  They trip an armed rig and, whatever the state, make `arm` refuse.

Trips from elsewhere (`RigSafety.trip`): ``watchdog`` (a side's valve commands stopped),
``overrun`` (the driver fell behind the sample clock), ``sampling_exception`` (an exception in
the sampling callback), and the board faults of `FATAL` (the sampling clock stopped or failed,
the FIFO overflowed, an A/D error, a failed libcaio call, the guardian died): these latch
for good, and `arm` refuses until the driver is restarted.

Each trip returns its message once, when it changes the state, for the log and diagnostics.
"""
import math
from dataclasses import dataclass

from dualpam_drivers.daq.rig_config import RigConfig

__all__ = ['ARMED', 'DISARMED', 'ESTOP', 'FATAL', 'STATES', 'TRIPPED', 'TRIP_KINDS',
           'RigReading', 'RigSafety']

DISARMED = 'disarmed'
ARMED = 'armed'
TRIPPED = 'tripped'
ESTOP = 'estop'
#: Arming states, in the order of their numeric code on the wire.
STATES = (DISARMED, ARMED, TRIPPED, ESTOP)

#: Every trip kind and what it means (doc/rig.md, "What each trip means").
TRIP_KINDS = {
    'pressure_sensor': 'a pressure sensor reads outside 1-5 V by more than sensor_margin_v '
                       '(broken wire, sensor unpowered)',
    'overpressure': 'a PAM is above p_trip_kpa',
    'angle_range': 'the angle is outside angle_trip_min_deg..angle_trip_max_deg',
    'angle_stale': 'no new angle sample for angle_stale_samples samples',
    'watchdog': 'a side sent no valve command for watchdog_samples samples',
    'overrun': 'max_backlog_samples sample sets waited at once: the driver fell behind',
    'sampling_exception': 'an exception in the sampling callback',
    'clock_stopped': 'no sample for clock_timeout_samples sample periods, or no first sample '
                     'within first_sample_timeout_s',
    'clock_error': "the AI board reported a sampling clock error",
    'fifo_overflow': "the AI board's FIFO overflowed",
    'ad_error': 'the AI board reported an A/D conversion error',
    'board_error': 'a libcaio call failed',
    'guardian_lost': 'the dead-man guardian process died',
}
#: Trips that latch until the driver is restarted (the board or the process is not sound).
FATAL = frozenset({'clock_stopped', 'clock_error', 'fifo_overflow', 'ad_error', 'board_error',
                   'guardian_lost'})


@dataclass(frozen=True)
class RigReading:
    """One sample as the trips see it.

    Attributes
    ----------
    pressure_v : (float, float)
        Raw pressure-sensor volts of A and B, V.
    pressure_kpa : (float, float)
        Calibrated gauge pressures of A and B, kPa.
    angle_deg : float
        Calibrated angle, deg (NaN before the first angle sample).
    angle_new : bool
        A new angle sample arrived since the previous sample.
    """

    pressure_v: tuple
    pressure_kpa: tuple
    angle_deg: float
    angle_new: bool


class RigSafety:
    """The arming state and the trip checks of one rig (`RigConfig` gives the limits)."""

    def __init__(self, cfg: RigConfig) -> None:
        self._cfg = cfg
        self.state = DISARMED
        self.reason: str | None = None   # why tripped or stopped
        self.problem: str | None = 'no sample yet'   # what the newest sample fails
        self.fatal: str | None = None    # a latched board fault
        self.fatal_kind: str | None = None   # its kind (a key of `TRIP_KINDS`)
        self.counts = dict.fromkeys(TRIP_KINDS, 0)
        self._stale = 0                  # samples since the newest angle sample

    @property
    def live(self) -> bool:
        """The valves follow the controller (armed); otherwise they are held at safe_v."""
        return self.state == ARMED

    # --- per sample -----------------------------------------------------------------------
    def check(self, r: RigReading) -> str | None:
        """Check one sample; the trip message if it trips an armed rig, else None."""
        self._stale = 0 if r.angle_new else self._stale + 1
        found = self._first_problem(r)
        self.problem = None if found is None else found[1]
        if found is not None and self.state == ARMED:
            return self._trip(*found)
        return None

    def _first_problem(self, r):
        cfg = self._cfg
        lo, hi = cfg.sensor_v_range
        for side, v in zip('AB', r.pressure_v):
            if not lo <= v <= hi:                # NaN fails too
                return 'pressure_sensor', (f'pressure sensor {side} reads {v:.3f} V, outside '
                                           f'{lo:.2f}-{hi:.2f} V (broken wire or no supply?)')
        for side, p in zip('AB', r.pressure_kpa):
            if p > cfg.p_trip_kpa:
                return 'overpressure', (f'PAM {side} at {p:.1f} kPa, above p_trip_kpa '
                                        f'{cfg.p_trip_kpa:g} kPa')
        if not math.isfinite(r.angle_deg):
            return 'angle_stale', 'no valid angle sample yet'
        if self._stale >= cfg.angle_stale_samples:
            return 'angle_stale', f'no new angle sample for {self._stale} samples'
        if not cfg.angle_trip_min_deg <= r.angle_deg <= cfg.angle_trip_max_deg:
            return 'angle_range', (f'angle {r.angle_deg:.1f} deg outside '
                                   f'{cfg.angle_trip_min_deg:g}..{cfg.angle_trip_max_deg:g} deg')
        return None

    # --- from elsewhere -------------------------------------------------------------------
    def trip(self, kind: str, detail: str) -> str | None:
        """A trip of `kind` (`TRIP_KINDS`) for `detail`; its message if it changed the state.

        Any trip of an armed rig vents and latches; a `FATAL` one latches whatever the state
        (reported once) and blocks `arm` until restart; others of an unarmed rig are counted.
        """
        if kind not in TRIP_KINDS:
            raise ValueError(f'unknown trip kind {kind!r}')
        if kind in FATAL and self.fatal is None:
            self.fatal, self.fatal_kind = f'{kind}: {detail}', kind
            self.counts[kind] += 1
            if self.state != ESTOP:
                self.state, self.reason = TRIPPED, self.fatal
            return self.fatal
        if self.state == ARMED:
            return self._trip(kind, detail)
        self.counts[kind] += 1
        return None

    def _trip(self, kind, detail):
        self.counts[kind] += 1
        self.state, self.reason = TRIPPED, f'{kind}: {detail}'
        return self.reason

    # --- commands -------------------------------------------------------------------------
    def arm(self) -> tuple[bool, str]:
        """Arm if every sensor of the newest sample is in range; ``(armed, message)``."""
        if self.fatal is not None:
            return False, f'not armed: {self.fatal} (restart the driver)'
        if self.state == ARMED:
            return True, 'already armed'
        if self.problem is not None:
            return False, f'not armed: {self.problem}'
        self.state, self.reason = ARMED, None
        return True, 'armed: the valves follow the controller'

    def disarm(self) -> str:
        """Back to safe_v (an armed rig becomes disarmed; a latched trip or estop stays)."""
        if self.state == ARMED:
            self.state = DISARMED
            return 'disarmed: valves at safe_v'
        return f'{self.state}: valves at safe_v'

    def estop(self) -> str:
        """Vent and latch until re-armed."""
        self.state, self.reason = ESTOP, 'estop requested'
        return 'estop: valves at safe_v until re-armed'

    def summary(self) -> dict:
        """``{'arming', 'trip_reason', 'trips.<kind>': count}`` for diagnostics."""
        out = {'arming': self.state, 'trip_reason': self.reason or ''}
        out.update({f'trips.{k}': n for k, n in self.counts.items()})
        return out
