"""One graph per domain and namespace: a command's claim (a lock file of this machine, then
discovery of a running driver), refused in one line that says how to choose another."""
import subprocess
import sys
import textwrap

import pytest

from dualpam_drivers.errors import CommandError
from dualpam_drivers.nodes.daq_driver import DaqDriverNode
from dualpam_drivers.ros import graph_claim
from dualpam_drivers.ros.teardown import destroy_nodes


@pytest.fixture
def claims(tmp_path, monkeypatch):
    monkeypatch.setattr(graph_claim, 'CLAIM_DIR', tmp_path / 'claims')
    return tmp_path / 'claims'


def test_a_second_claim_of_a_namespace_is_refused_until_the_first_lets_go(claims, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '37')
    first = graph_claim.claim('/arm1', wait_s=0.0)
    with pytest.raises(CommandError) as refused:
        graph_claim.claim('/arm1', 'a second graph', wait_s=0.0)
    line = str(refused.value)
    assert '\n' not in line
    assert line.startswith('ROS_DOMAIN_ID 37, namespace /arm1 is taken by a graph started on '
                           'this machine (process ')
    assert '--namespace NAME' in line and 'ROS_DOMAIN_ID=N' in line
    with graph_claim.claim('/arm2', wait_s=0.0):     # another namespace is free
        pass
    first.release()
    graph_claim.claim('/arm1', wait_s=0.0).release()  # free again
    assert sorted(p.name for p in claims.iterdir()) == ['domain37-arm1.lock',
                                                        'domain37-arm2.lock']


@pytest.mark.slow
def test_a_claim_held_by_another_process_is_refused_and_freed_when_it_dies(claims):
    holder = subprocess.Popen([sys.executable, '-c', textwrap.dedent(f'''
        import sys, time
        from pathlib import Path
        from dualpam_drivers.ros import graph_claim
        graph_claim.CLAIM_DIR = Path({str(claims)!r})
        held = graph_claim.claim('/', wait_s=0.0)
        print('held', flush=True)
        time.sleep(60)
        ''')], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        with pytest.raises(CommandError, match=rf'namespace / is taken by a graph started on '
                                               rf'this machine \(process {holder.pid}\)'):
            graph_claim.claim('/', wait_s=0.0)
    finally:
        holder.kill()
        holder.wait()
    graph_claim.claim('/', wait_s=0.0).release()      # the kernel let go of the dead one's


def test_a_running_driver_is_found_by_discovery_and_refuses_the_claim(claims, context):
    """A graph started by hand (no claim file): its driver, seen by the probe."""
    driver = DaqDriverNode(context=context, namespace='/arm3')
    try:
        found = graph_claim.running_graph('/arm3', wait_s=3.0)
        assert found == graph_claim.RunningGraph('/arm3/daq_driver', driver.graph.id)
        assert graph_claim.running_graph('/arm4', wait_s=0.2) is None
        # (the announcement may come later than the node under load: then the line names the
        # driver alone)
        with pytest.raises(CommandError, match=r'namespace /arm3 is taken by a running graph '
                                               r'\(its driver /arm3/daq_driver(, graph_id '
                                               + driver.graph.id + r')?\)'):
            graph_claim.claim('/arm3', wait_s=3.0)
        assert list(claims.iterdir())                 # its file is left, not held
    finally:
        driver.close()
        destroy_nodes([driver])
    graph_claim.claim('/arm3', wait_s=0.0).release()  # the graph gone: claimable again
