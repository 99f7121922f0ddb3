"""xsarm_twist: does the PX100's derived Jacobian predict its end-effector twist?

Layers, with imports pointing one way (docs/architecture.md):

- ``core``: numpy only. Model, kinematics, estimators, comparison, dances, safety.
- ``sim``: the servo model and the Interbotix configs. It does not import ``core``.
- ``analysis``: recordings, replay, metrics, report, sweeps. It uses ``core`` and ``sim``.
- ``ros``: the nodes and the runner, on top of ``core`` and ``sim``.
- ``commands``: the ``xsarm-twist`` subcommands, on top of everything (``cli`` dispatches).

``core``, ``sim`` and ``analysis`` never import ``ros`` or ``commands``, and run without ROS.
``resources`` locates the shipped data files for every layer.

One exception remains for now: some ``commands`` import rclpy. ``tests/test_architecture.py``
checks all of this.
"""

__version__ = "0.1.0"
