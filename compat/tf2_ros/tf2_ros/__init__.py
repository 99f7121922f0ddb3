"""tf2_ros's Python API, embedded: Buffer, TransformListener, the broadcasters and tf2's exceptions.

The same modules and names as ROS 2's tf2_ros package (``from tf2_ros import TransformException``,
``from tf2_ros.buffer import Buffer``, ``from tf2_ros.transform_listener import TransformListener``, ...),
implemented in Python over ``tf2_py``. ``xsarm_twist`` installs it into its virtual environment only
when no real tf2_ros is importable; in a ROS 2 workspace the real one is used (docs/environment.md).
Not provided: the action-based BufferClient and buffer server.
"""

from tf2_py import *  # noqa: F401,F403 - BufferCore and the exceptions, as the real package re-exports them

from .buffer import *  # noqa: F401,F403
from .buffer_interface import *  # noqa: F401,F403
from .static_transform_broadcaster import *  # noqa: F401,F403
from .transform_broadcaster import *  # noqa: F401,F403
from .transform_listener import *  # noqa: F401,F403

#: Marks this implementation (the real package has no such attribute).
__embedded_in__ = "xsarm_twist"
