"""Hot standbys of the graph's nodes, for the kill test (`test/bringup/test_process_graph.py`).

Restarting a killed node as a new process costs its imports (a few hundred ms of CPU) and a
fresh DDS discovery of its endpoints (on a loaded 2-core machine 0.3-3 s until its first
message gets through).  The kill test restarts 120 nodes, so it keeps a standby instead: this
process imports rclpy and every node module once, then on ``spawn NAME`` (a line on stdin)
forks a child, which builds node NAME of the graph (exactly as the bring-up composes it,
`bringup.node_factories`, with the graph's parameters) in a participant of its own, prints
``built PID NAME``, waits until its endpoints have met the graph's (discovery takes 0-3 s
here), prints ``ready PID NAME`` and waits without spinning: it publishes nothing and runs no
callback.  SIGUSR1 activates it: it spins its node until
SIGINT or SIGTERM, or until it is killed, which is what the test does next.

A standby is a real node process: its own pid, its own participant, its own node.  Run this
as ``test/helpers/peer_zygote.py GRAPH_ID`` (the identity of the graph it stands by for) with
``OPENBLAS_NUM_THREADS=1`` so that nothing runs a thread when it forks.  Stdin at EOF
stops the children that are still alive (SIGINT, then SIGKILL after `STOP_GRACE_S`) and ends
this process.
"""
import os
import signal
import sys
import time
import traceback

import rclpy
from rclpy.signals import SignalHandlerOptions

from dualpam_bringup.node_table import GRAPH, graph_name
from dualpam_bringup.sim_bringup import GraphOptions, node_factories
from dualpam_drivers.ros import dds_transport
from dualpam_drivers.ros.runtime import make_executor, spin_until
from dualpam_drivers.ros.stop_signals import stop_request
from dualpam_drivers.ros.teardown import destroy_nodes

#: The graph the standbys belong to: real time, the package's parameters, and the test's
#: graph identity (``test/helpers/peer_zygote.py GRAPH_ID``), as the test's graph.
OPTIONS = GraphOptions(lockstep=False, graph_id=sys.argv[1])
#: Endpoints that need not meet a peer: the node's own plumbing, and K_P (nobody reads it).
UNMATCHED = ('/rosout', '/parameter_events', '/diagnostics', '/pam_a/kp', '/pam_b/kp')
#: Longest wait for the endpoints to meet the graph's, s (then ready anyway).
MATCH_WAIT_S = 10.0
#: How long the children have to end on SIGINT once stdin is at EOF, s.
STOP_GRACE_S = 10.0


def say(line: str) -> None:
    """One line on stdout in one write, so that the children's lines never interleave."""
    os.write(sys.stdout.fileno(), (line + '\n').encode())


def matched(node) -> bool:
    """Every endpoint of `node` on a graph topic has met one of the graph's."""
    return (all(s.get_publisher_count() for s in node.subscriptions
                if s.topic_name not in UNMATCHED)
            and all(p.get_subscription_count() for p in node.publishers
                    if p.topic_name not in UNMATCHED))


def run_child(name: str, factory) -> None:
    """The standby: its node built and met now, spun from SIGUSR1 until a stop signal."""
    stop_signal = stop_request()
    parent = os.getppid()

    def stop():                          # a signal, or the zygote is gone
        return stop_signal() or os.getppid() != parent

    go = []
    signal.signal(signal.SIGUSR1, lambda *_: go.append(True))
    dds_transport.select()
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor('events', context)
    node, code = None, 0
    try:
        node = factory(context)
        say(f'built {os.getpid()} {name}')
        end = time.monotonic() + MATCH_WAIT_S
        while not (matched(node) or stop()) and time.monotonic() < end:
            time.sleep(0.01)
        say(f'ready {os.getpid()} {name}')
        while not (go or stop()):
            time.sleep(0.01)
        if not stop():
            executor.add_node(node)
            spin_until(executor, context, stop=stop)
        if node is not None and hasattr(node, 'close'):
            node.close()
    except BaseException:            # a forked child must never return into the zygote
        traceback.print_exc()
        code = 1
    finally:
        if node is not None:
            destroy_nodes([node])
        rclpy.try_shutdown(context=context)
        os._exit(code)


def reap(children: set) -> None:
    """Forget the children that have exited (and reap them)."""
    for pid in list(children):
        if os.waitpid(pid, os.WNOHANG)[0] == pid:
            children.discard(pid)


def stop_children(children: set, grace_s: float = STOP_GRACE_S) -> None:
    """SIGINT every live child (it closes its node), then SIGKILL what is left after
    `grace_s`: only this process's own children, which it has not reaped, so never a pid
    that now belongs to someone else."""
    reap(children)
    for pid in children:
        os.kill(pid, signal.SIGINT)
    end = time.monotonic() + grace_s
    while children and time.monotonic() < end:
        time.sleep(0.02)
        reap(children)
    for pid in children:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


def main() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the test stops it: stdin at EOF
    factories = dict(zip((graph_name(exe, ns) for exe, ns in GRAPH),
                         node_factories(OPTIONS)))
    children = set()
    for line in sys.stdin:
        reap(children)
        command, _, name = line.strip().partition(' ')
        if command != 'spawn' or name not in factories:
            say(f'error {line.strip()!r}')
            continue
        pid = os.fork()
        if pid == 0:
            run_child(name, factories[name])
        children.add(pid)
    stop_children(children)


if __name__ == '__main__':
    main()
