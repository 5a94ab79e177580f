"""Destroying a context's last nodes without Fast DDS's teardown hang.

What hung (measured; doc/graph.md, "A node process never hangs in its teardown"): when the
last node of a context is destroyed, rmw_fastrtps deletes the context's DDS participant, and
first removes its discovery listener with ``DomainParticipant::set_listener(nullptr)``, whose
timeout is infinite.  In the Fast DDS 2.14.5 library of the pinned wheels, the wait for a
running discovery callback converts that infinite steady-clock deadline to the system clock,
which overflows: ``pthread_cond_timedwait`` fails at once, without releasing the participant's
mutex, and the call spins for ever.  It only waits when a discovery callback (a peer's
endpoint or participant coming or going) is running in one of the participant's threads, and
that callback needs the same mutex to end.  A graph stopped all at once is just that moment.
The stuck process burns a core and no signal ends it (rclpy holds the GIL through
``rcl_node_fini``, so no Python handler runs).  The same busy wait is eProsima/Fast-DDS
issue #6513 (https://github.com/eProsima/Fast-DDS/issues/6513).

The way round: `detach_discovery_listener` removes the listener first, with a finite timeout,
which waits as it should (the mutex is released, the callback ends).  The participant's own
``set_listener(nullptr)`` then finds no listener to wait for.  `destroy_nodes` does both.

Only for Fast DDS (rmw_fastrtps_cpp): with another RMW, or a library without these symbols,
nothing is detached and the nodes are destroyed as usual.
"""
import ctypes
import os
from collections.abc import Iterable

from rclpy.node import Node

__all__ = ['DETACH_TIMEOUT_S', 'RMW_LIBRARY', 'destroy_nodes', 'detach_discovery_listener']

#: Longest wait for a running discovery callback to end, s (whole seconds: Fast DDS's unit).
DETACH_TIMEOUT_S = 5
#: The RMW library (loaded by rclpy when it is the RMW) and the C++ symbols used:
#: ``rmw_fastrtps_cpp::get_domain_participant(rmw_node_t *)`` (its public API) and
#: ``eprosima::fastdds::dds::DomainParticipant::set_listener(DomainParticipantListener *,
#: std::chrono::seconds)`` (Itanium C++ ABI names).
RMW_LIBRARY = 'librmw_fastrtps_cpp.so'
_GET_PARTICIPANT = '_ZN16rmw_fastrtps_cpp22get_domain_participantEP10rmw_node_s'
_SET_LISTENER = ('_ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_25'
                 'DomainParticipantListenerENSt6chrono8durationIlSt5ratioILl1ELl1EEEE')
_RCL_LIBRARY = 'librcl.so'
_RETCODE_OK = 0


def _loaded(name: str) -> ctypes.CDLL | None:
    """`name` if this process has already loaded it (never loads it), else None."""
    try:
        return ctypes.CDLL(name, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    except OSError:
        return None


def detach_discovery_listener(node: Node, timeout_s: int = DETACH_TIMEOUT_S) -> bool:
    """Remove the discovery listener of the DDS participant of `node`'s context.

    Call it only when every node of that context is about to be destroyed: from then on, the
    context's graph (node and topic names, publisher counts) no longer follows discovery.
    Waits up to `timeout_s` [s] for a running discovery callback.  Returns True if the
    listener is detached; False with another RMW, without the symbols, or when the callback
    did not end in time.
    """
    rmw, rcl = _loaded(RMW_LIBRARY), _loaded(_RCL_LIBRARY)
    try:
        get_participant = getattr(rmw, _GET_PARTICIPANT)
        set_listener = getattr(rmw, _SET_LISTENER)     # found in rmw's dependency, Fast DDS
        rmw_handle = rcl.rcl_node_get_rmw_handle
    except AttributeError:                             # not loaded (None), or no such symbol
        return False
    rmw_handle.argtypes, rmw_handle.restype = [ctypes.c_void_p], ctypes.c_void_p
    get_participant.argtypes, get_participant.restype = [ctypes.c_void_p], ctypes.c_void_p
    set_listener.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64]
    set_listener.restype = ctypes.c_uint32
    participant = get_participant(rmw_handle(node.handle.pointer))
    if not participant:                                # a node of another RMW
        return False
    if set_listener(participant, None, int(timeout_s)) != _RETCODE_OK:
        node.get_logger().warn(f'a DDS discovery callback still ran after {timeout_s} s: '
                               'the participant\'s deletion may hang')
        return False
    return True


def destroy_nodes(nodes: Iterable[Node]) -> None:
    """Destroy `nodes`, in order: the last nodes of their context, whose DDS participant goes
    with the last of them.  Its discovery listener is detached first."""
    nodes = list(nodes)
    if nodes:
        detach_discovery_listener(nodes[0])
    for node in nodes:
        node.destroy_node()
