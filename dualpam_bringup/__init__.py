"""Bring-up: the top layer (may import every other), named after ROS's ``<robot>_bringup``.

The ``dualpam`` command line (`cli`) and the package's node table (`node_table`); starting the
node graph on the simulated plant (`sim_bringup`) and on the real rig (`rig_bringup`,
`rig_critical`, `rig_check`); the main job (`main_job`) and the parameters pre-check
(`params_check`); how a graph's processes start and end (`graph`); the benchmarks (`bench`).
"""
