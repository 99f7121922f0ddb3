"""xsarm_twist: does the PX100's derived Jacobian predict its end-effector twist?

Layers (dependencies point one way): ``core`` (numpy only) <- ``sim`` <- ``ros``; ``core`` <-
``analysis``; ``cli`` on top. Only ``xsarm_twist.ros`` imports rclpy or message types.
"""

__version__ = "0.1.0"
