"""`make_executor` where ``sys.stderr`` is not a file: the EventsExecutor enables
`faulthandler`, which needs a file descriptor, and a graph run in-process under pytest's
``capsys`` (or from a notebook) ended with "a node failed: UnsupportedOperation: fileno"."""
import faulthandler
import io
import sys

import pytest
import rclpy
from rclpy.node import Node

from dualpam_drivers.ros.runtime import make_executor, run_nodes


def test_an_events_executor_dumps_crashes_to_fd_2_when_stderr_has_no_descriptor(monkeypatch):
    monkeypatch.setattr(sys, 'stderr', io.StringIO())
    with pytest.raises(io.UnsupportedOperation):
        faulthandler.enable()                      # what rclpy's EventsExecutor does
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    try:
        executor = make_executor('events', context)
        assert faulthandler.is_enabled()
        assert sys.stderr.getvalue() == ''         # the stream that was in place is left alone
        executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize('executor', ('events', 'single'))
def test_nodes_run_in_process_under_capsys(executor, capsys, node_process_signals):
    code = run_nodes([lambda ctx: Node('capsys_probe', context=ctx)], ['capsys'],
                     executor=executor, duration_s=0.2)
    assert code == 0, capsys.readouterr().err
