"""The angle sensor's paths: the Bend Labs protocol, smbus2 on a fake I2C bus, the serial bridge
on a pseudo-terminal, and the age of the newest sample.

Expected bytes are worked out by hand from the protocol (3-byte packets, int16 little endian
of 1/64 deg, rate ticks = 16384 / Hz truncated as in the sensor library's table).
"""
import os
import time

import pytest
import serial

from dualpam_drivers.daq.angle import bendlabs
from dualpam_drivers.daq.angle.i2c_sensor import BendLabsI2c
from dualpam_drivers.daq.angle.serial_bridge import (
    SerialBridge,
    checksum,
    format_line,
    parse_line,
)
from dualpam_drivers.daq.angle.source import AngleAge, AngleSample
from dualpam_drivers.errors import CommandError
from dualpam_sim.rig_emulator.fake_i2c import FakeBendLabsBus


def wait_for(condition, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < end, 'timed out'
        time.sleep(0.002)


# --- protocol --------------------------------------------------------------------------------
def test_packets_by_hand():
    # 30 deg = 1920 counts = 0x0780 -> 80 07; -0.5 deg = -32 = 0xffe0 -> e0 ff
    assert bendlabs.encode_sample(30.0) == bytes([0, 0x80, 0x07])
    assert bendlabs.encode_sample(-0.5) == bytes([0, 0xe0, 0xff])
    assert bendlabs.decode_sample(bytes([0, 0x80, 0x07])) == 30.0
    assert bendlabs.decode_sample(bytes([0, 0xff, 0x7f])) == 32767 / 64
    assert bendlabs.decode_sample(bytes([2, 12, 0])) is None       # a device-id packet
    assert bendlabs.decode_sample(bytes([0, 1])) is None           # short
    assert bendlabs.encode_sample(1e6) == bytes([0, 0xff, 0x7f])   # saturates
    assert bendlabs.run(True) == bytes([0, 1, 0]) and bendlabs.polled(True) == bytes([5, 1, 0])
    assert bendlabs.sample_rate(500) == bytes([1, 32, 0])          # 16384 / 500 -> 32
    assert bendlabs.sample_rate(10) == bytes([1, 0x66, 0x06])      # 1638 = 0x0666
    assert bendlabs.calibrate(bendlabs.CALIBRATE_SECOND, 90) == bytes([7, 1, 90])
    with pytest.raises(ValueError):
        bendlabs.ticks(1000)
    with pytest.raises(ValueError):
        bendlabs.calibrate(bendlabs.CALIBRATE_FIRST, 300)


def test_rate_table_of_the_sensor_library():
    table = {1: 16384, 10: 1638, 20: 819, 50: 327, 100: 163, 200: 81, 333: 49, 500: 32}
    assert {hz: bendlabs.ticks(hz) for hz in table} == table


# --- I2C through smbus2 ----------------------------------------------------------------------
@pytest.mark.parametrize('mode, expected', [('free_run', 'free_run'), ('polled', 'polled')])
def test_i2c_sensor_set_up_and_samples(mode, expected):
    bus = FakeBendLabsBus()
    bus.angle_deg = 12.34
    sensor = BendLabsI2c(bus, mode=mode, rate_hz=200.0)
    sensor.start()
    try:
        assert bus.written[:2] == [bendlabs.run(False), bendlabs.get_device_id()]
        assert bus.rate_ticks == 81 and bus.mode == expected
        wait_for(lambda: sensor.latest() is not None)
        first = sensor.latest()
        assert first.raw == round(12.34 * 64) / 64          # one count is 1/64 deg
        bus.angle_deg = -20.0
        wait_for(lambda: sensor.latest().raw == -20.0)
        assert sensor.latest().seq > first.seq
        assert sensor.latest().received_ns > first.received_ns
    finally:
        sensor.stop()
    assert bus.written[-1] == bendlabs.run(False) and bus.mode is None


def test_i2c_errors_are_counted_and_give_no_new_samples():
    bus = FakeBendLabsBus()
    sensor = BendLabsI2c(bus, rate_hz=500.0)
    sensor.start()
    try:
        wait_for(lambda: sensor.latest() is not None)
        bus.io_error = True
        wait_for(lambda: sensor.errors.get('io_error', 0) >= 3)
        seq = sensor.latest().seq
        time.sleep(0.02)
        assert sensor.latest().seq == seq                   # nothing new while unplugged
        bus.io_error, bus.garbage = False, True
        wait_for(lambda: sensor.errors.get('bad_packet', 0) >= 3)
        assert sensor.latest().seq == seq
        bus.garbage = False
        wait_for(lambda: sensor.latest().seq > seq)
    finally:
        sensor.stop()


def test_i2c_refuses_what_is_not_a_one_axis_sensor():
    with pytest.raises(CommandError, match='no Bend Labs one-axis sensor'):
        BendLabsI2c(FakeBendLabsBus(device_type=2)).start()           # two-axis
    with pytest.raises(CommandError, match='address 0x13'):
        BendLabsI2c(FakeBendLabsBus(), address=0x13).start()          # nobody there
    with pytest.raises(CommandError, match='/nonexistent/i2c-7'):
        BendLabsI2c('/nonexistent/i2c-7').start()


# --- serial bridge ---------------------------------------------------------------------------
def test_line_format_by_hand():
    # XOR of 'ADS,17,1920' = 0x5a
    assert format_line(17, 1920) == b'$ADS,17,1920*5A\r\n'
    assert parse_line(b'$ADS,17,1920*5A\r\n') == (17, 1920)
    assert parse_line(b'$ADS,17,1920*5B\r\n') is None          # checksum
    assert parse_line(b'$ADS,17,19x0*5A') is None
    assert parse_line(b'ADS,17,1920*5A') is None
    assert parse_line(format_line(65536 + 3, -32768)) == (3, -32768)   # seq wraps
    too_big = b'ADS,1,40000'                                 # beyond int16
    assert parse_line(b'$' + too_big + b'*%02X' % checksum(too_big)) is None


def test_serial_bridge_on_a_pseudo_terminal():
    master, slave = os.openpty()
    port = serial.Serial(os.ttyname(slave), 115200, timeout=0.05)
    bridge = SerialBridge(port)
    bridge.start()
    try:
        os.write(master, format_line(1, 1920) + format_line(2, 1984))
        wait_for(lambda: bridge.latest() is not None and bridge.latest().seq == 2)
        assert bridge.latest().raw == 31.0                   # 1984 / 64
        os.write(master, b'$ADS,3,0*00\r\nnoise\r\n' + format_line(6, -640))   # 4, 5 lost
        wait_for(lambda: bridge.latest().raw == -10.0)
        assert bridge.errors == {'bad_line': 2, 'lost': 3}   # seq 3 was bad: 3, 4, 5 missing
    finally:
        bridge.stop()
        port.close()
        os.close(master)
        os.close(slave)


def test_serial_bridge_refuses_a_missing_port():
    with pytest.raises(CommandError, match='/dev/nonexistent-tty'):
        SerialBridge('/dev/nonexistent-tty').start()


# --- age -------------------------------------------------------------------------------------
def test_angle_age_by_hand():
    age = AngleAge()
    assert not age.update(None, 10)
    assert age.update(AngleSample(1.0, received_ns=1_000_000, seq=1), now_ns=3_000_000)
    assert age.age_s == pytest.approx(0.002)
    assert not age.update(AngleSample(1.0, 1_000_000, 1), now_ns=5_000_000)   # same sample
    assert age.age_s == pytest.approx(0.004)
    assert age.update(AngleSample(2.0, 5_500_000, 2), now_ns=6_000_000)
    s = age.summary()
    assert s['angle_age_ms'] == pytest.approx(0.5) and s['angle_age_max_ms'] == pytest.approx(4.0)
    assert s['angle_samples'] == 2
    assert age.summary()['angle_age_max_ms'] == 0.0       # the maximum restarts
