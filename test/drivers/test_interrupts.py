"""SIGINT and SIGTERM during a command (`dualpam_drivers.interrupts`): raised in the block,
held to the end of a `deferred` block, later signals ignored, the handlers put back."""
import os
import signal

import pytest

from dualpam_drivers.errors import CommandError
from dualpam_drivers.interrupts import Interrupted, deferred, interruptible, run_interruptible


def test_a_signal_in_the_block_is_raised_there_and_the_handlers_come_back():
    before = signal.getsignal(signal.SIGTERM)
    reached = []
    with pytest.raises(Interrupted) as info:
        with interruptible():
            os.kill(os.getpid(), signal.SIGTERM)
            reached.append('after the signal')
    assert reached == [] and info.value.exit_code == 143
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_deferred_block_runs_to_its_end_and_then_raises():
    steps = []
    with pytest.raises(Interrupted) as info:
        with interruptible():
            with deferred():
                os.kill(os.getpid(), signal.SIGINT)
                steps.append('rest of the block')
                with deferred():                     # nested: held to the outer block's end
                    steps.append('inner block')
                steps.append('end of the outer block')
            steps.append('after it')
    assert steps == ['rest of the block', 'inner block', 'end of the outer block']
    assert info.value.exit_code == 130


def test_a_second_signal_is_ignored_while_the_first_one_is_cleaned_up():
    cleaned = []
    with pytest.raises(Interrupted) as info:
        with interruptible():
            try:
                os.kill(os.getpid(), signal.SIGTERM)
            finally:
                os.kill(os.getpid(), signal.SIGINT)     # would raise again in the cleanup
                cleaned.append(True)
    assert cleaned == [True] and info.value.signal == signal.SIGTERM


def test_outside_an_interruptible_block_deferred_changes_nothing():
    with pytest.raises(Interrupted):
        with interruptible():
            os.kill(os.getpid(), signal.SIGTERM)
    before = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
    with deferred():
        pass                             # that interruption is over: nothing is raised here
    assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == before


def test_run_interruptible_says_what_stopped_it_in_one_line(capsys):
    def work():
        with deferred():
            os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError('not reached: the deferred block raises at its end')

    assert run_interruptible('dualpam x', work, left='nothing measured') == 143
    assert capsys.readouterr().err == 'dualpam x: interrupted by SIGTERM; nothing measured\n'


def test_a_command_error_after_a_signal_is_the_interruption():
    """A library that turned the interruption into its own error cannot hide it."""
    with pytest.raises(Interrupted):
        with interruptible():
            try:
                os.kill(os.getpid(), signal.SIGTERM)
            except Interrupted:
                raise CommandError('undecodable message') from None
