"""The libcaio bindings against the fake board compiled here with ``cc``.

- the fake exports every function the bindings declare, with the same C prototypes (the
  bindings' table is turned into C declarations and compiled together with the fake: a
  mismatch does not compile), and C ``long`` is the bindings' ``c_long``;
- volts set in shared memory come back quantised as a 16-bit +-10 V converter gives them
  (`analog_scaling.quantize_ai`); written volts appear quantised on the outputs; a write out
  of range is refused whole; error codes carry AioGetErrorString's text; injected codes
  surface;
- the clocked input, gated one tick at a time: one event per sample set, the sets in order,
  several sets waiting when the reader was slow, the FIFO overflow and a clock error as
  events and status bits.
"""
import ctypes
import os
import subprocess
import threading

import pytest

from dualpam_drivers.daq import analog_scaling as scaling
from dualpam_drivers.daq.contec import caio as aio
from dualpam_sim.rig_emulator.fake_board import SOURCE


@pytest.fixture
def caio(board):
    return aio.Caio(str(board.library))


_C_TYPES = {ctypes.c_short: 'short', ctypes.c_long: 'long', ctypes.c_float: 'float',
            ctypes.c_char_p: 'char *', ctypes.c_void_p: 'void *',
            ctypes.POINTER(ctypes.c_short): 'short *', ctypes.POINTER(ctypes.c_long): 'long *',
            ctypes.POINTER(ctypes.c_float): 'float *',
            aio.AI_CALLBACK: 'long (*)(short, short, short, long, void *)'}


@pytest.mark.slow
def test_the_fake_has_the_prototypes_the_bindings_declare(tmp_path):
    decls = []
    for name, args in aio.PROTOTYPES.items():
        params = ', '.join(_C_TYPES[a] for a in args)
        params = params.replace('long (*)(short, short, short, long, void *)',
                                'long (*pProc)(short, short, short, long, void *)')
        decls.append(f'long {name}({params});')
    unit = tmp_path / 'check.c'
    unit.write_text('\n'.join(decls) + f'\n#include "{SOURCE}"\n')
    out = subprocess.run(['cc', '-fsyntax-only', '-Wall', '-Werror', str(unit)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert ctypes.sizeof(ctypes.c_long) == 8          # x86-64: C long is 8 bytes


@pytest.mark.slow
def test_a_mismatched_prototype_does_not_compile(tmp_path):
    """The check above can fail: an int32 where caio.h has long is caught."""
    unit = tmp_path / 'bad.c'
    unit.write_text(f'int AioExit(short Id);\n#include "{SOURCE}"\n')
    out = subprocess.run(['cc', '-fsyntax-only', str(unit)], capture_output=True, text=True)
    assert out.returncode != 0 and 'conflicting types' in out.stderr


def test_inputs_and_outputs_through_shared_memory(board, caio):
    ai, ao = caio.init('AIO000'), caio.init('AIO001')
    assert caio.max_channels(ai, output=False) == 16 and caio.max_channels(ao, output=True) == 8
    caio.set_ai_range_all(ai, aio.RANGES['PM10'])
    caio.set_ai_channels(ai, 3)
    volts = {0: 1.2345, 1: -3.3, 2: 12.0}               # 12 V saturates at the top code
    board.set_ai('AIO000', volts)
    data = aio.float_array(3)
    caio.multi_ai(ai, data)
    assert list(data) == [pytest.approx(float(scaling.quantize_ai(v)), abs=1e-7)
                          for v in volts.values()]
    assert data[2] == pytest.approx(10.0 - 20.0 / 65536, abs=1e-7)
    caio.set_ao_range_all(ao, aio.RANGES['PM10'])
    out = aio.float_array(2)
    out[0], out[1] = 3.3, 7.0
    caio.multi_ao(ao, out)
    # +-10 V over 65536 codes: code = floor((v + 10) / 20 * 65536 + 0.5): 3.3 V -> 43581,
    # 7 V -> floor(55705.6 + 0.5) = 55706
    assert board.ao('AIO001')[:2] == (pytest.approx(-10.0 + 43581 * 20 / 65536),
                                      pytest.approx(-10.0 + 55706 * 20 / 65536))
    assert board.ao_writes('AIO001') == 1
    assert board.dev('AIO001').ao_write_pid == os.getpid()
    out[1] = 10.5
    with pytest.raises(aio.CaioError, match='AioMultiAoEx failed with code 20004: .*out of range'):
        caio.multi_ao(ao, out)
    assert board.ao_writes('AIO001') == 1 and board.ao('AIO001')[0] == pytest.approx(3.3, abs=2e-4)
    caio.set_ao_range_all(ao, aio.RANGES['P10'])
    out[0], out[1] = -0.1, 1.0
    with pytest.raises(aio.CaioError):
        caio.multi_ao(ao, out)                          # 0-10 V range: -0.1 V refused
    caio.exit(ai)
    caio.exit(ao)
    assert board.dev('AIO000').open_count == 0


def test_errors_carry_the_library_message(board, caio):
    with pytest.raises(aio.CaioError) as err:
        caio.init('AIO009')
    assert str(err.value) == ('AioInit (AIO009) failed with code 10002: '
                              'fake libcaio: no device of that name')
    ao = caio.init('AIO001')
    board.inject('AioSetAoRangeAll', 31337, count=2)
    for _ in range(2):
        with pytest.raises(aio.CaioError, match='code 31337'):
            caio.set_ao_range_all(ao, 0)
    caio.set_ao_range_all(ao, 0)                        # the injection is used up
    with pytest.raises(aio.CaioError, match='code 20001'):
        caio.stop_ai(99)                                # an id never opened


def test_a_library_that_is_not_libcaio_is_refused_in_one_line(tmp_path):
    from dualpam_drivers.errors import CommandError
    with pytest.raises(CommandError, match='cannot load the Contec library'):
        aio.Caio(str(tmp_path / 'missing.so'))
    with pytest.raises(CommandError, match='has no AioInit'):
        aio.Caio('libm.so.6')


class Events:
    """A callback that drains the FIFO as the backend does, recording what it saw."""

    def __init__(self, caio, ai, n_ch, hold=None):
        self.caio, self.ai, self.n_ch, self.hold = caio, ai, n_ch, hold
        self.messages, self.sets = [], []
        self.buf = aio.float_array(n_ch * 64)
        self.seen = threading.Event()

    def __call__(self, dev_id, event, w_param, l_param, param):
        self.messages.append(event)
        if event == aio.AIOM_AIE_DATA_NUM:
            if self.hold is not None:
                self.hold.wait(5.0)
            n = self.caio.ai_sampling_count(self.ai)
            got = self.caio.ai_sampling_data(self.ai, n, self.buf)
            self.sets.append([tuple(round(self.buf[k * self.n_ch + i], 3)
                                    for i in range(self.n_ch)) for k in range(got)])
        self.seen.set()
        return 0


def start_clocked(caio, board, events):
    ai = events.ai
    caio.reset_device(ai)
    caio.set_ai_channels(ai, events.n_ch)
    caio.set_ai_range_all(ai, 0)
    caio.configure_clocked_ai(ai, 2000.0)
    caio.set_ai_callback(ai, events, aio.AIE_DATA_NUM | aio.AIE_OFERR | aio.AIE_SCERR)
    caio.reset_ai_memory(ai)
    board.gate('AIO000')
    caio.start_ai(ai)


def tick(board, events, volts=None):
    if volts is not None:
        board.set_ai('AIO000', volts)
    events.seen.clear()
    board.permit('AIO000')
    assert events.seen.wait(5.0)


def test_clocked_input_one_event_per_set_in_order(board, caio):
    ai = caio.init('AIO000')
    events = Events(caio, ai, 2)
    start_clocked(caio, board, events)
    for k in range(5):
        tick(board, events, {0: k, 1: -k})
    caio.stop_ai(ai)
    assert events.messages == [aio.AIOM_AIE_DATA_NUM] * 5
    assert events.sets == [[(k, -k)] for k in range(5)]
    assert caio.ai_status(ai) & aio.AIS_BUSY == 0
    caio.exit(ai)


def test_a_slow_reader_finds_several_sets_waiting(board, caio):
    ai = caio.init('AIO000')
    hold = threading.Event()
    events = Events(caio, ai, 1, hold=hold)
    start_clocked(caio, board, events)
    board.set_ai('AIO000', {0: 1.0})
    board.permit('AIO000')                              # set 1: the callback now holds
    assert board.wait(lambda: board.latches('AIO000') == 1)
    for v in (2.0, 3.0):
        board.set_ai('AIO000', {0: v})
        board.permit('AIO000')
        assert board.wait(lambda: board.dev('AIO000').ai_fifo_count == v)
    hold.set()
    assert board.wait(lambda: sum(len(s) for s in events.sets) == 3)
    caio.stop_ai(ai)
    assert events.sets[0] == [(1.0,), (2.0,), (3.0,)]   # all three, in order, at once
    caio.exit(ai)


@pytest.mark.parametrize('fault, message, bit', [
    ('overflow', aio.AIOM_AIE_OFERR, aio.AIS_OFERR),
    ('clock_error', aio.AIOM_AIE_SCERR, aio.AIS_SCERR)])
def test_fifo_overflow_and_clock_errors_stop_the_conversion(board, caio, fault, message, bit):
    ai = caio.init('AIO000')
    events = Events(caio, ai, 1)
    start_clocked(caio, board, events)
    tick(board, events, {0: 1.0})
    getattr(board, fault)('AIO000')
    tick(board, events)
    assert events.messages == [aio.AIOM_AIE_DATA_NUM, message]
    status = caio.ai_status(ai)
    assert status & bit and not status & aio.AIS_BUSY
    assert board.wait(lambda: not board.dev('AIO000').ai_running)
    caio.reset_ai_status(ai)
    assert caio.ai_status(ai) & bit == 0
    caio.exit(ai)
