"""A graph's processes: all nodes in one process, node children, the link vent, how a run ended,
CPU pinning and real-time priority."""
