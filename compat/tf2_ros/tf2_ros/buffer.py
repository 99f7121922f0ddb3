"""Buffer: tf2's BufferCore with the ROS conveniences of tf2_ros.

- ``lookup_transform`` / ``can_transform`` (and ``_full``) take an optional ``timeout``
  (``rclpy.duration.Duration``): a non-zero timeout polls every 20 ms for up to that long, measured
  on the system clock as the real Buffer does (so it blocks the calling callback; with the listener's
  node spun by the same single-threaded executor no new data can arrive meanwhile). After the wait,
  ``lookup_transform`` raises tf2's exception (Lookup/Connectivity/Extrapolation), never a
  ``TimeoutException``; ``can_transform`` returns False.
- ``wait_for_transform_async`` returns an ``rclpy.task.Future`` completed with the transform as soon
  as it becomes available (checked on every ``set_transform``); ``lookup_transform_async`` awaits it.
- With a ``node``, the buffer serves ``tf2_frames`` (``tf2_msgs/srv/FrameGraph``, when that service
  type is installed) and watches the node's clock: a jump back in time of more than 1 s, or a change
  of clock source (sim time switched on), clears the buffer, as tf2_ros does.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from time import sleep

import rclpy
import rclpy.clock
import rclpy.logging
import rclpy.task
import tf2_py as tf2
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration

from .buffer_interface import NO_WAIT, BufferInterface

__all__ = ["Buffer"]


class Buffer(tf2.BufferCore, BufferInterface):
    """Known frames and their history, with waiting and asynchronous lookups.

    Args:
        cache_time: how long each frame's history is kept (``rclpy.duration.Duration``); 10 s if None.
        node: if given, its clock is watched for jumps and the ``tf2_frames`` service is offered on it.
    """

    def __init__(self, cache_time: Duration | None = None, node=None) -> None:
        if cache_time is not None:
            tf2.BufferCore.__init__(self, cache_time)
        else:
            tf2.BufferCore.__init__(self)
        BufferInterface.__init__(self)
        self._new_data_callbacks: list[Callable[[], None]] = []
        self._callbacks_to_remove: list[Callable[[], None]] = []
        self._callbacks_lock = threading.RLock()
        if node is not None:
            self.srv = self._frame_graph_service(node)
            self.clock = node.get_clock()
        else:
            self.clock = rclpy.clock.Clock()
        threshold = JumpThreshold(min_forward=None, min_backward=Duration(seconds=-1), on_clock_change=True)
        self.jump_handle = self.clock.create_jump_callback(threshold, post_callback=self.time_jump_callback)

    def _frame_graph_service(self, node):
        try:
            from tf2_msgs.srv import FrameGraph
        except ImportError:
            return None
        return node.create_service(
            FrameGraph, "tf2_frames", lambda req, res: FrameGraph.Response(frame_yaml=self.all_frames_as_yaml()))

    def time_jump_callback(self, time_jump) -> None:
        rclpy.logging.get_logger("tf2_buffer").warning("Detected jump back in time. Clearing tf buffer.")
        self.clear()

    def set_transform(self, transform, authority: str) -> None:
        super().set_transform(transform, authority)
        self._call_new_data_callbacks()

    def set_transform_static(self, transform, authority: str) -> None:
        super().set_transform_static(transform, authority)
        self._call_new_data_callbacks()

    def _call_new_data_callbacks(self) -> None:
        with self._callbacks_lock:
            for callback in list(self._new_data_callbacks):
                callback()
            for callback in self._callbacks_to_remove:
                if callback in self._new_data_callbacks:
                    self._new_data_callbacks.remove(callback)
            self._callbacks_to_remove.clear()

    def _remove_callback(self, callback: Callable[[], None]) -> None:
        with self._callbacks_lock:
            self._callbacks_to_remove.append(callback)

    def _add_callback(self, callback: Callable[[], None]) -> None:
        with self._callbacks_lock:
            self._new_data_callbacks.append(callback)

    # ------------------------------------------------------------------ lookups
    def lookup_transform(self, target_frame: str, source_frame: str, time, timeout: Duration = NO_WAIT):
        """The transform from ``source_frame`` to ``target_frame`` at ``time`` (``rclpy.time.Time()``:
        the latest common time), waiting up to ``timeout`` for it.

        Raises:
            LookupException, ConnectivityException, ExtrapolationException, InvalidArgumentException.
        """
        self.can_transform(target_frame, source_frame, time, timeout)
        return self.lookup_transform_core(target_frame, source_frame, time)

    async def lookup_transform_async(self, target_frame: str, source_frame: str, time):
        """Await the transform from ``source_frame`` to ``target_frame`` at ``time``."""
        await self.wait_for_transform_async(target_frame, source_frame, time)
        return self.lookup_transform_core(target_frame, source_frame, time)

    def lookup_transform_full(self, target_frame: str, target_time, source_frame: str, source_time,
                              fixed_frame: str, timeout: Duration = NO_WAIT):
        """The transform from ``source_frame`` at ``source_time`` to ``target_frame`` at ``target_time``,
        through ``fixed_frame`` (assumed not to move in between), waiting up to ``timeout``."""
        self.can_transform_full(target_frame, target_time, source_frame, source_time, fixed_frame, timeout)
        return self.lookup_transform_full_core(target_frame, target_time, source_frame, source_time, fixed_frame)

    async def lookup_transform_full_async(self, target_frame: str, target_time, source_frame: str, source_time,
                                          fixed_frame: str):
        """Await the transform of ``lookup_transform_full``."""
        await self.wait_for_transform_full_async(target_frame, target_time, source_frame, source_time, fixed_frame)
        return self.lookup_transform_full_core(target_frame, target_time, source_frame, source_time, fixed_frame)

    @staticmethod
    def _wait(timeout: Duration, available: Callable[[], bool]) -> None:
        if timeout == Duration():
            return
        clock = rclpy.clock.Clock()
        start = clock.now()
        # A clock that jumps back by more than 3 s (a bag loop) ends the wait, as in tf2_ros.
        while clock.now() < start + timeout and not available() and \
                (clock.now() + Duration(seconds=3.0)) >= start:
            sleep(0.02)

    def can_transform(self, target_frame: str, source_frame: str, time, timeout: Duration = NO_WAIT,
                      return_debug_tuple: bool = False):
        """Whether the transform is available (after waiting up to ``timeout``): 1 or 0, an int as in
        tf2_ros; never raises for a missing frame or time. With ``return_debug_tuple``: (1 or 0, tf2's
        reason)."""
        self._wait(timeout, lambda: self.can_transform_core(target_frame, source_frame, time)[0])
        result = self.can_transform_core(target_frame, source_frame, time)
        return result if return_debug_tuple else result[0]

    def can_transform_full(self, target_frame: str, target_time, source_frame: str, source_time,
                           fixed_frame: str, timeout: Duration = NO_WAIT, return_debug_tuple: bool = False):
        """As ``can_transform``, for ``lookup_transform_full``."""
        def available() -> bool:
            return self.can_transform_full_core(target_frame, target_time, source_frame, source_time, fixed_frame)[0]

        self._wait(timeout, available)
        result = self.can_transform_full_core(target_frame, target_time, source_frame, source_time, fixed_frame)
        return result if return_debug_tuple else result[0]

    def wait_for_transform_async(self, target_frame: str, source_frame: str, time) -> rclpy.task.Future:
        """A future that completes with the transform once it is available."""
        return self._future(
            lambda: self.can_transform_core(target_frame, source_frame, time)[0],
            lambda: self.lookup_transform(target_frame, source_frame, time))

    def wait_for_transform_full_async(self, target_frame: str, target_time, source_frame: str, source_time,
                                      fixed_frame: str) -> rclpy.task.Future:
        """A future that completes with the full transform once it is available."""
        return self._future(
            lambda: self.can_transform_full_core(target_frame, target_time, source_frame, source_time,
                                                 fixed_frame)[0],
            lambda: self.lookup_transform_full_core(target_frame, target_time, source_frame, source_time,
                                                    fixed_frame))

    def _future(self, available: Callable[[], bool], lookup: Callable) -> rclpy.task.Future:
        fut = rclpy.task.Future()
        if available():
            fut.set_result(lookup())
            return fut

        def on_new_data() -> None:
            try:
                if not fut.done() and available():
                    fut.set_result(lookup())
            except BaseException as e:  # handed to whoever awaits the future
                fut.set_exception(e)

        self._add_callback(on_new_data)
        fut.add_done_callback(lambda _: self._remove_callback(on_new_data))
        return fut
