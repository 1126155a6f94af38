"""uav-oran: a UAV as a mobile O-RAN Radio Unit learning outage-aware trajectories.

Importing the package registers the Gymnasium environment ``uavoran/UavTrajectory-v0``.
"""

__version__ = "0.1.0"

from uavoran import env as _env  # noqa: F401  (registers the gymnasium env)
