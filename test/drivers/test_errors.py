"""`CommandError` is one line for the user whatever it quotes."""
from dualpam_drivers.bags.reader import BagError
from dualpam_drivers.errors import CommandError


def test_line_breaks_in_a_reason_are_shown_escaped():
    exc = BagError("bag_0.mcap: foreign MCAP profile 'x\ny\r' (expected 'ros2')")
    assert isinstance(exc, CommandError)
    assert str(exc) == "bag_0.mcap: foreign MCAP profile 'x\\ny\\r' (expected 'ros2')"
    assert len(str(exc).splitlines()) == 1
    assert str(CommandError('plain reason')) == 'plain reason'


def test_every_character_python_splits_lines_at_is_shown_escaped():
    # str.splitlines() breaks at more than \n and \r: these are all of its boundaries
    breaks = '\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029'
    exc = CommandError(f"profile '{breaks}\tros2' é")
    assert str(exc) == ("profile '\\n\\r\\x0b\\x0c\\x1c\\x1d\\x1e\\x85\\u2028\\u2029\\tros2' é")
    assert len(str(exc).splitlines()) == 1
