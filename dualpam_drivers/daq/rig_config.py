"""The real rig's wiring and limits (`SPECS`, ``rig.*``) and the validated `RigConfig` they build.

Pure, so `dualpam rig check`-style tools and tests read it without rclpy.  Every parameter is
read-only: they describe the boards, the wiring, the sensors' calibration and the trip limits
(doc/rig.md).  They are the ``rig.*`` parameters of the DAQ driver; ``config/rig.yaml`` holds
them in ROS params-file format (nested ``rig:`` keys), and `load_rig_file` reads that file
without ROS.

Conventions: a valve command is in the controller's convention (above the 5 V centre
pressurises the PAM); a ``reversed`` valve has its PAM on the MPYE port that pressurises below
the centre, so the board gets ``2 * centre - command``.  Pressure sensors:
``P [kPa gauge] = (V - offset_v) * kpa_per_v``.  The angle's raw reading is deg for the I2C
sensor and the serial bridge and V for an AI channel; two points map it to deg.
"""
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from dualpam_drivers import rig
from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.sensor_scale import LinearCalibration
from dualpam_drivers.errors import CommandError
from dualpam_drivers.parameters import ParamSpec, defaults

__all__ = ['ANGLE_SOURCES', 'PREFIX', 'SAMPLING', 'SENSOR_MAX_V', 'SENSOR_MIN_V', 'SPECS',
           'RigConfig', 'load_rig_file', 'rig_values']

#: Prefix of the rig's parameters on the driver.
PREFIX = 'rig.'
#: How the samples are timed.
SAMPLING = ('board_clock', 'software')
#: Where the bending angle comes from.
ANGLE_SOURCES = ('i2c', 'serial', 'ai')
#: Pressure-sensor output over its 0-1 MPa gauge span, V (SMC PSE540A-R06: 1-5 V).
SENSOR_MIN_V = scaling.PRESSURE_OFFSET_V
SENSOR_MAX_V = scaling.PRESSURE_OFFSET_V + 1000.0 * scaling.PRESSURE_V_PER_KPA


def _spec(name, default, description, *args, **kwargs):
    return ParamSpec(PREFIX + name, default, description, *args, read_only=True, **kwargs)


SPECS = (
    # boards
    _spec('library', 'libcaio.so',
          "Contec API-AIO(LNX) library: a path, or a name the dynamic loader finds"),
    _spec('ai_device', 'AIO000',
          'AI board (AI-1616L-LPE) device name, as in /proc/contec_aio.config'),
    _spec('ao_device', 'AIO001',
          'AO board (AO-1608L-LPE) device name, as in /proc/contec_aio.config'),
    _spec('ai_range', 'PM10', 'AI range (the driver scales and checks saturation for +-10 V)',
          choices=('PM10',)),
    _spec('ao_range', 'PM10', 'AO range: PM10 (+-10 V, the AO-1608L-LPE) or P10 (0-10 V)',
          choices=('PM10', 'P10')),
    _spec('sampling', 'board_clock',
          "Sample timing: the AI board's sampling clock (FIFO, one event per sample set) or "
          'software (AioMultiAiEx on a monotonic absolute-time loop)', choices=SAMPLING),
    _spec('clock_timeout_samples', 10,
          'Trip (vent) when no sample came for this many sample periods, samples', 2, 10000),
    _spec('first_sample_timeout_s', 1.0,
          'Trip clock_stopped (fatal) when the first sample set has not come this long after '
          'sampling started (board start-up; never shorter than clock_timeout_samples '
          'periods), s', 0.1, 60.0),
    _spec('max_backlog_samples', 5,
          'Trip (vent) when this many sample sets wait at once (the driver fell behind), samples',
          2, 1000),
    _spec('guardian', True,
          'Start the dead-man guardian: a child process that writes safe_v when the driver dies'),
    # wiring
    _spec('ai_channel_pressure_a', 0, 'AI channel of pressure sensor A', 0, 15),
    _spec('ai_channel_pressure_b', 1, 'AI channel of pressure sensor B', 0, 15),
    _spec('ai_channel_angle', 2, "AI channel of the angle signal (angle_source 'ai' only)",
          0, 15),
    _spec('ao_channel_valve_a', 0, 'AO channel of valve A (MPYE-5)', 0, 7),
    _spec('ao_channel_valve_b', 1, 'AO channel of valve B (MPYE-5)', 0, 7),
    _spec('valve_a_reversed', False,
          "PAM A is on the valve port that pressurises below 5 V: write 10 V - command"),
    _spec('valve_b_reversed', False,
          "PAM B is on the valve port that pressurises below 5 V: write 10 V - command"),
    # pressure calibration
    _spec('pressure_a_offset_v', SENSOR_MIN_V, 'Pressure sensor A output at 0 kPa gauge, V',
          0.0, 5.0),
    _spec('pressure_a_kpa_per_v', 1.0 / scaling.PRESSURE_V_PER_KPA,
          'Pressure sensor A gain, kPa/V (PSE540A-R06: 250)', 1.0, 10000.0),
    _spec('pressure_b_offset_v', SENSOR_MIN_V, 'Pressure sensor B output at 0 kPa gauge, V',
          0.0, 5.0),
    _spec('pressure_b_kpa_per_v', 1.0 / scaling.PRESSURE_V_PER_KPA,
          'Pressure sensor B gain, kPa/V (PSE540A-R06: 250)', 1.0, 10000.0),
    # angle sensor
    _spec('angle_source', 'i2c',
          'Angle source: Bend Labs sensor on Linux i2c-dev, a serial bridge, or an AI channel',
          choices=ANGLE_SOURCES),
    _spec('angle_i2c_bus', '/dev/i2c-1', 'I2C bus device of the angle sensor'),
    _spec('angle_i2c_address', 0x12, 'I2C address of the angle sensor (Bend Labs: 0x12 = 18)',
          0x08, 0x77),
    _spec('angle_i2c_mode', 'free_run',
          'Angle sensor mode: free_run (it samples at angle_rate_hz) or polled (one per read)',
          choices=('free_run', 'polled')),
    _spec('angle_rate_hz', 500.0, 'Angle sensor sample (free run) or poll rate, Hz', 1.0, 500.0),
    _spec('angle_serial_port', '/dev/ttyACM0', 'Serial device of the angle bridge'),
    _spec('angle_serial_baud', 115200, 'Baud rate of the angle bridge, bit/s', 9600, 4000000),
    _spec('angle_cal_raw_1', 0.0, 'Angle calibration point 1: raw reading (deg; V for ai)',
          -1000.0, 1000.0),
    _spec('angle_cal_deg_1', 0.0, 'Angle calibration point 1: true angle, deg', -180.0, 180.0),
    _spec('angle_cal_raw_2', 90.0, 'Angle calibration point 2: raw reading (deg; V for ai)',
          -1000.0, 1000.0),
    _spec('angle_cal_deg_2', 90.0, 'Angle calibration point 2: true angle, deg', -180.0, 180.0),
    # safety
    _spec('safe_v', rig.VALVE_MIN_V,
          'Valve command while disarmed, tripped or stopped (0 V: full exhaust), V',
          rig.VALVE_MIN_V, rig.VALVE_MAX_V),
    _spec('p_trip_kpa', 750.0,
          "Trip (vent) above this gauge pressure, below the sensor's 1 MPa span, kPa",
          50.0, 950.0),
    _spec('sensor_margin_v', 0.25,
          'Trip when a pressure sensor reads outside 1-5 V by more than this (wire), V',
          0.05, 0.9),
    _spec('angle_trip_min_deg', -100.0, 'Trip (vent) below this angle, deg', -180.0, 180.0),
    _spec('angle_trip_max_deg', 100.0, 'Trip (vent) above this angle, deg', -180.0, 180.0),
    _spec('angle_stale_samples', 10,
          'Trip (vent) when no new angle sample came for this many samples, samples', 1, 10000),
)


@dataclass(frozen=True)
class RigConfig:
    """Validated rig settings: the `SPECS` values without the ``rig.`` prefix (units there)."""

    library: str
    ai_device: str
    ao_device: str
    ai_range: str
    ao_range: str
    sampling: str
    clock_timeout_samples: int
    first_sample_timeout_s: float
    max_backlog_samples: int
    guardian: bool
    ai_channel_pressure_a: int
    ai_channel_pressure_b: int
    ai_channel_angle: int
    ao_channel_valve_a: int
    ao_channel_valve_b: int
    valve_a_reversed: bool
    valve_b_reversed: bool
    pressure_a_offset_v: float
    pressure_a_kpa_per_v: float
    pressure_b_offset_v: float
    pressure_b_kpa_per_v: float
    angle_source: str
    angle_i2c_bus: str
    angle_i2c_address: int
    angle_i2c_mode: str
    angle_rate_hz: float
    angle_serial_port: str
    angle_serial_baud: int
    angle_cal_raw_1: float
    angle_cal_deg_1: float
    angle_cal_raw_2: float
    angle_cal_deg_2: float
    safe_v: float
    p_trip_kpa: float
    sensor_margin_v: float
    angle_trip_min_deg: float
    angle_trip_max_deg: float
    angle_stale_samples: int

    @classmethod
    def from_values(cls, v: dict) -> 'RigConfig':
        """Build from ``{'rig.name': value}`` of `SPECS`; ValueError for an inconsistent set."""
        c = cls(**{f.name: v[PREFIX + f.name] for f in fields(cls)})
        ai = [c.ai_channel_pressure_a, c.ai_channel_pressure_b]
        if c.angle_source == 'ai':
            ai.append(c.ai_channel_angle)
        if len(set(ai)) != len(ai):
            raise ValueError(f'rig AI channels must differ, got {ai}')
        if c.ao_channel_valve_a == c.ao_channel_valve_b:
            raise ValueError('rig.ao_channel_valve_a and rig.ao_channel_valve_b must differ')
        if not c.angle_trip_min_deg < c.angle_trip_max_deg:
            raise ValueError('rig.angle_trip_min_deg must be < rig.angle_trip_max_deg')
        for side in 'ab':
            at_trip = getattr(c, f'pressure_{side}_offset_v') + \
                c.p_trip_kpa / getattr(c, f'pressure_{side}_kpa_per_v')
            if at_trip >= SENSOR_MAX_V + c.sensor_margin_v:
                raise ValueError(f'rig.p_trip_kpa {c.p_trip_kpa} kPa reads {at_trip:.2f} V on '
                                 f'sensor {side.upper()}, beyond the wire check: lower it')
        c.angle_calibration              # raises ValueError unless two distinct points
        return c

    @property
    def pressure_calibration(self) -> tuple:
        """`LinearCalibration` of sensors A and B: volts -> kPa gauge."""
        return (LinearCalibration(self.pressure_a_offset_v, self.pressure_a_kpa_per_v),
                LinearCalibration(self.pressure_b_offset_v, self.pressure_b_kpa_per_v))

    @property
    def angle_calibration(self) -> LinearCalibration:
        """`LinearCalibration` of the angle: raw reading -> deg."""
        return LinearCalibration.two_point(self.angle_cal_raw_1, self.angle_cal_deg_1,
                                           self.angle_cal_raw_2, self.angle_cal_deg_2)

    @property
    def sensor_v_range(self) -> tuple:
        """Pressure-sensor volts outside which the wire is taken as broken, V."""
        return SENSOR_MIN_V - self.sensor_margin_v, SENSOR_MAX_V + self.sensor_margin_v

    @property
    def ai_channels(self) -> tuple:
        """AI channels of one sample set ``(pressure A, pressure B, angle or None)``."""
        angle = self.ai_channel_angle if self.angle_source == 'ai' else None
        return self.ai_channel_pressure_a, self.ai_channel_pressure_b, angle

    @property
    def ao_channels(self) -> tuple:
        """AO channels of valves A and B."""
        return self.ao_channel_valve_a, self.ao_channel_valve_b

    def board_volts(self, command: tuple) -> tuple:
        """Valve commands ``(v_a, v_b)`` [V] -> the AO volts of valves A and B (plumbing)."""
        rev = (self.valve_a_reversed, self.valve_b_reversed)
        return tuple(2.0 * rig.VALVE_CENTRE_V - v if r else v for v, r in zip(command, rev))

    def command_volts(self, board: tuple) -> tuple:
        """AO volts of valves A and B -> valve commands (the inverse of `board_volts`)."""
        return self.board_volts(board)

    @property
    def safe_board_volts(self) -> tuple:
        """The AO volts of valves A and B that vent both PAMs, V."""
        return self.board_volts((self.safe_v, self.safe_v))


def rig_values(params: dict) -> dict:
    """``{'rig.name': value}`` from a params-file block (nested ``rig:`` keys or dotted names):
    the defaults of `SPECS` overridden by `params`, each checked.

    Raises
    ------
    ValueError
        For an unknown ``rig.*`` name or an invalid value.
    """
    flat = {}

    def walk(prefix, node):
        for key, val in node.items():
            name = f'{prefix}{key}'
            if isinstance(val, dict):
                walk(name + '.', val)
            else:
                flat[name] = val

    walk('', params)
    values = defaults(SPECS)
    specs = {s.name: s for s in SPECS}
    for name, val in flat.items():
        if not name.startswith(PREFIX):
            continue
        if name not in specs:
            raise ValueError(f'unknown rig parameter {name!r}')
        spec = specs[name]
        if spec.kind is float and type(val) is int:
            val = float(val)
        spec.check(val)
        values[name] = val
    return values


def load_rig_file(path: str | Path, node: str = '/daq_driver') -> RigConfig:
    """The `RigConfig` of `node`'s block in a ROS params file such as ``config/rig.yaml``
    (``/daq_driver:``, or ``/**/daq_driver:`` for a driver in any namespace).

    Raises
    ------
    CommandError
        When the file is missing or malformed, or a value is invalid (one line).
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as exc:
        raise CommandError(f'cannot read rig config {path}: {exc}') from None
    block = None
    if isinstance(doc, dict):            # the node's own block, else the one for any namespace
        block = doc.get(node, doc.get('/**/' + node.rstrip('/').rpartition('/')[2]))
    params = block.get('ros__parameters') if isinstance(block, dict) else None
    if not isinstance(params, dict):
        raise CommandError(f'{path}: no {node}: ros__parameters block')
    try:
        return RigConfig.from_values(rig_values(params))
    except ValueError as exc:
        raise CommandError(f'{path}: {exc}') from None
