"""ridepsd_ros: the ROS 2 face of ridepsd (node, message conversion, bag tools).

Thin by design: all physics lives in the framework-free ``ridepsd`` core.
"""
