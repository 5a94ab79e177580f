"""Copy other nodes' parameters into a bag's ``custom_data`` through their parameter services.

Which nodes, which parameters and as what text: `dualpam_drivers.bags.parameter_snapshot`.
"""
import functools
from collections.abc import Iterable

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.task import Future

from dualpam_drivers.bags.parameter_snapshot import custom_data_entries
from dualpam_drivers.bags.writer import BagWriter

__all__ = ['ParameterSnapshot']


class ParameterSnapshot:
    """Copies the parameters of some nodes into `writer`'s ``custom_data`` once they appear.

    Uses the nodes' standard ListParameters and GetParameters services asynchronously; the
    responses arrive when `node`'s executor spins.

    Parameters
    ----------
    node : rclpy.node.Node
        Node that sees the graph and owns the service clients.
    writer : BagWriter
        The bag whose ``custom_data`` gets the entries.
    node_names : iterable of str
        Full names of the nodes to copy.
    """

    def __init__(self, node: Node, writer: BagWriter, node_names: Iterable[str]) -> None:
        self._node = node
        self._writer = writer
        self._waiting = set(node_names)   # not asked yet
        self._clients = {}
        self.done = set()

    def poll(self) -> None:
        """Ask the nodes whose parameter services have appeared since the last call."""
        if not self._waiting:
            return
        present = {(ns.rstrip('/') + '/' + n) for n, ns in
                   self._node.get_node_names_and_namespaces()}
        for name in sorted(self._waiting & present):
            client = self._clients.get(name)
            if client is None:
                client = self._clients[name] = self._node.create_client(
                    ListParameters, f'{name}/list_parameters')
            if client.service_is_ready():
                self._waiting.discard(name)
                future = client.call_async(ListParameters.Request())
                future.add_done_callback(functools.partial(self._listed, name))

    def _listed(self, name: str, future: Future) -> None:
        names = list(future.result().result.names)
        client = self._clients[name + '/get'] = self._node.create_client(
            GetParameters, f'{name}/get_parameters')
        get = client.call_async(GetParameters.Request(names=names))
        get.add_done_callback(functools.partial(self._got, name, names))

    def _got(self, name: str, names: list[str], future: Future) -> None:
        values = [parameter_value_to_python(v) for v in future.result().values]
        self._writer.custom_data.update(custom_data_entries(name, zip(names, values)))
        self.done.add(name)
        self._node.get_logger().info(f'parameters of {name} copied into custom_data')
