"""`reference` node: the reference angle theta_d, one value per sample, on ``/reference``.

The reference is sampled on the DAQ's sample clock: for every new sample on ``/joint_states``
it publishes theta_d at that sample's time (`sensor_msgs/JointState`, rad), stamped with the
sample's stamp, so the position loops pair reference and angle exactly, in real time and in
lockstep (where the same sample clock is the simulated one).  A repeated sample is answered
with the same value (`StampGate`); an older one is ignored.

Generators are the core's (`dualpam_control.core.references`, parameters in
`dualpam_control.core.reference_config`): ``sinusoid`` (paper Sec. IV: centre, amplitude,
period, cycles), ``compound`` (irregular, frequent changes; seeded) or ``table`` (a CSV file
with columns ``time_s``, ``angle_deg``), played ``repeats`` times.  With ``autostart`` the
reference starts at the first sample; otherwise it holds its t = 0 value until the ``~/start``
service (`std_srvs/Trigger`) starts it at the next sample; ``~/start`` again restarts it.
After its end it holds the last value.  Changing a reference parameter swaps the generator at
the next sample (time keeps running from the same start).
"""
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from dualpam_control.core.reference_config import SPECS, ReferenceConfig
from dualpam_drivers import units
from dualpam_drivers.ros import wire
from dualpam_drivers.ros.executable import run_main
from dualpam_drivers.ros.graph_identity import GraphIdentity
from dualpam_drivers.ros.params import ValidatedParameters
from dualpam_drivers.ros.runtime import CycleMonitor, run_nodes
from dualpam_drivers.sampling.stamp_gate import Arrival, StampGate
from dualpam_drivers.topics import in_graph

__all__ = ['ReferenceNode', 'main']


class ReferenceNode(Node):
    """Publishes theta_d at each sample's time."""

    def __init__(self, **kwargs) -> None:
        super().__init__('reference', **kwargs)
        self.params = ValidatedParameters(self, SPECS, ReferenceConfig.from_values)
        v = self.params.values
        graph_ns = self.get_namespace()
        self.monitor = CycleMonitor(self, graph_ns, extra=lambda: {
            'started': self.t_start_ns is not None})
        # answers are refilled in turn: the gate keeps only the newest
        self._answers = wire.JointStateRing((v['joint_name'],))
        self.graph = GraphIdentity(self, graph_ns, outgoing=self._answers.messages)
        self._samples = in_graph(graph_ns, wire.JOINT_STATES)
        self._pub = self.create_publisher(JointState, in_graph(graph_ns, wire.REFERENCE),
                                          wire.sample_pub_qos(v['lockstep']))
        self.create_subscription(JointState, self._samples, self._on_sample,
                                 wire.sample_sub_qos(v['lockstep']))
        self.create_service(Trigger, '~/start', self._on_start)
        self.t_start_ns = None           # stamp at which the reference started
        self._start_next = v['autostart']
        self._gate = StampGate()         # answers: the newest reference message

    def _on_start(self, _request, response):
        self._start_next = True
        response.success = True
        response.message = 'reference starts at the next sample'
        return response

    def _on_sample(self, msg):
        t0 = CycleMonitor.begin()
        if not self.graph.ours(msg, self._samples):
            return
        stamp = wire.stamp_ns(msg.header)
        arrival = self._gate.arrive(stamp)
        if arrival is Arrival.REPEAT:
            for answer in self._gate.answers:
                self._pub.publish(answer)
        if arrival is not Arrival.NEW:
            return
        if self._start_next:
            self.t_start_ns, self._start_next = stamp, False
        t = 0.0 if self.t_start_ns is None else units.ns_to_s(stamp - self.t_start_ns)
        theta_d = float(self.params.config.generator.value(t))
        answer = self._answers.fill(stamp, (units.deg_to_rad(theta_d),))
        self._gate.accept(stamp)
        self._gate.remember(stamp, answer)
        self._pub.publish(answer)
        self.monitor.end(t0)


def main(args: list[str] | None = None) -> None:
    """Run the `reference` node (``--ros-args`` as for ``ros2 run dualpam reference``)."""
    raise SystemExit(run_nodes([lambda ctx: ReferenceNode(context=ctx)], args,
                               prog='reference'))


if __name__ == '__main__':
    run_main(main)
