"""`teardown`: the DDS participant's discovery listener is detached before a context's last
nodes go, and the nodes still go as before.

Why (doc/graph.md, "A node process never hangs in its teardown"): Fast DDS 2.14.5 deletes a
participant by first removing that listener with an infinite timeout, which spins for ever if
a discovery callback is running then.  The listener is read here through Fast DDS's own
``DomainParticipant::get_listener``, which `teardown` does not use.
"""
import ast
import ctypes
import os
import time

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node

from dualpam_drivers.ros import teardown
from dualpam_drivers.ros.runtime import run_nodes, run_self_looping_node

from helpers import TESTS

_GET_LISTENER = '_ZNK8eprosima7fastdds3dds17DomainParticipant12get_listenerEv'


def _listener(node):
    """Address of the discovery listener of `node`'s participant (None: no listener)."""
    rmw = ctypes.CDLL(teardown.RMW_LIBRARY, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    rcl = ctypes.CDLL('librcl.so', mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    rmw_node = rcl.rcl_node_get_rmw_handle
    rmw_node.argtypes, rmw_node.restype = [ctypes.c_void_p], ctypes.c_void_p
    get_participant = getattr(rmw, '_ZN16rmw_fastrtps_cpp22get_domain_participantEP10rmw_node_s')
    get_participant.argtypes, get_participant.restype = [ctypes.c_void_p], ctypes.c_void_p
    get_listener = getattr(rmw, _GET_LISTENER)
    get_listener.argtypes, get_listener.restype = [ctypes.c_void_p], ctypes.c_void_p
    return get_listener(get_participant(rmw_node(node.handle.pointer)))


def _destroyed(node):
    try:
        node.get_node_names()
    except InvalidHandle:
        return True
    return False


def test_detaching_leaves_the_participant_without_a_listener(context):
    a = rclpy.create_node('teardown_a', context=context)
    b = rclpy.create_node('teardown_b', context=context)
    assert _listener(a) is not None           # rmw_fastrtps's own, while the context runs
    assert teardown.detach_discovery_listener(b)
    assert _listener(a) is None and _listener(b) is None    # one participant per context
    teardown.destroy_nodes([a, b])
    assert _destroyed(a) and _destroyed(b)


def test_a_peer_sees_the_nodes_leave_at_once(context):
    """The participant is still deleted properly: its nodes leave a peer's graph when they
    are destroyed, not after the participant's lease (Fast DDS: 20 s)."""
    other = rclpy.Context()
    rclpy.init(context=other)
    probe = rclpy.create_node('teardown_probe', context=context)
    try:
        nodes = [rclpy.create_node(f'teardown_leaving_{i}', context=other) for i in range(2)]

        def names():
            return {name for name, _ in probe.get_node_names_and_namespaces()}

        end = time.monotonic() + 10.0
        while not {'teardown_leaving_0', 'teardown_leaving_1'} <= names():
            assert time.monotonic() < end, names()
            time.sleep(0.05)
        teardown.destroy_nodes(nodes)
        end = time.monotonic() + 3.0
        while names() & {'teardown_leaving_0', 'teardown_leaving_1'}:
            assert time.monotonic() < end, names()
            time.sleep(0.05)
    finally:
        rclpy.try_shutdown(context=other)
        teardown.destroy_nodes([probe])


def test_without_fast_dds_nothing_is_detached_and_the_nodes_still_go(context, monkeypatch):
    monkeypatch.setattr(teardown, 'RMW_LIBRARY', 'libdualpam_no_such_rmw.so')
    node = rclpy.create_node('teardown_other_rmw', context=context)
    assert not teardown.detach_discovery_listener(node)
    teardown.destroy_nodes([node])
    assert _destroyed(node)


def test_run_nodes_destroys_its_nodes_with_the_listener_detached(node_process_signals):
    seen = []

    class Probe(Node):
        def destroy_node(self):
            seen.append(_listener(self))
            super().destroy_node()

    code = run_nodes([lambda ctx, i=i: Probe(f'teardown_run_{i}', context=ctx) for i in (0, 1)],
                     ['teardown'], duration_s=0.2)
    assert (code, seen) == (0, [None, None])


def test_run_self_looping_node_detaches_the_listener_before_close(node_process_signals):
    seen = []

    class Looping(Node):
        def run(self, should_stop):
            pass

        def close(self):
            seen.append(_listener(self))
            self.destroy_node()

    code = run_self_looping_node(lambda ctx: Looping('teardown_looping', context=ctx),
                                 ['teardown'], 'teardown', ())
    assert (code, seen) == (0, [None])


def test_the_suite_destroys_its_own_nodes_through_destroy_nodes():
    """Outside a node's own `destroy_node` or `close`, no test calls ``destroy_node()``: a
    test process destroys its nodes while the node processes it watches go away, just when
    rmw's own teardown can hang (doc/testing.md, "Isolation")."""
    calls = []
    for path in sorted(TESTS.rglob('*.py')):
        tree = ast.parse(path.read_text())
        exempt = {id(call) for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
                  and f.name in ('destroy_node', 'close') for call in ast.walk(f)}
        calls += [f'{path.name}:{n.lineno}' for n in ast.walk(tree)
                  if isinstance(n, ast.Call) and getattr(n.func, 'attr', '') == 'destroy_node'
                  and id(n) not in exempt]
    assert calls == []
