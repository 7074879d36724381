"""``python -m ridepsd_ros``: run the ride-monitor node (accepts --ros-args)."""

import sys

from .node import main

sys.exit(main())
