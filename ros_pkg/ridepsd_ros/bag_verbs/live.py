"""rclpy for a verb that runs on the ROS graph (``play``, ``record``)."""

from __future__ import annotations

from contextlib import contextmanager

__all__ = ["ros_graph"]


@contextmanager
def ros_graph(ros_args: list[str]):
    """rclpy initialised with ``ros_args`` and an executor; Ctrl-C or an external
    shutdown ends the block quietly (the verb's own ``finally`` still runs)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.impl.implementation_singleton import rclpy_implementation

    rclpy.init(args=["ridepsd-bag", *ros_args])
    executor = SingleThreadedExecutor()
    try:
        yield executor
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except rclpy_implementation.RCLError:
        # Ctrl-C shuts the context down from rclpy's signal handler: a spin that began
        # between the verb's rclpy.ok() and that moment finds the context invalid
        if rclpy.ok():
            raise
    finally:
        executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
