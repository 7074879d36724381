"""The online runtime, an application of the library: the speed-indexed ``predictor``
and its verified on-disk ``cache``, the ``monitor`` decision logic shared by the ROS node
and bag analysis, and ``workers`` (processes that never outlive their parent)."""
