"""xsarm_twist: does the PX100's derived Jacobian predict its end-effector twist?

Layers, with imports pointing one way (docs/architecture.md):

- ``core``: numpy only. The contract (``core.contract``: names, frames, topics, thresholds),
  model, kinematics, estimators, comparison, the monitor, dances, safety.
- ``sim``: the servo model and the Interbotix configs. Of ``core`` it reads only the contract and
  the YAML loader.
- ``analysis``: recordings, replay, one ``Analysis`` of a run, metrics, the report that renders
  it, sweeps. It uses ``core`` and ``sim``.
- ``ros``: the nodes, the runner and ``ros.launch`` (what the commands call to start nodes), on
  top of ``core`` and ``sim``.
- ``commands``: the ``xsarm-twist`` subcommands, on top of everything (``cli`` dispatches); they
  parse arguments and call the other layers.

``core``, ``sim`` and ``analysis`` never import ``ros`` or ``commands``, and run without ROS.
Only ``ros`` imports rclpy and ROS packages. ``resources`` locates the shipped data files for
every layer. ``tests/test_architecture.py`` checks all of this.
"""

__version__ = "0.1.0"
