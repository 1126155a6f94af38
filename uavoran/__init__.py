"""uav-oran: a UAV as a mobile O-RAN Radio Unit learning outage-aware trajectories.

Importing the package loads nothing else: ``import uavoran.env`` registers the Gymnasium
environment ``uavoran/UavTrajectory-v0`` (so a service that needs only the wire, such as the
Shared Data Layer, never loads Gymnasium or the channel models).
"""

__version__ = "0.1.0"
