"""The xApp's settings: the system's :class:`~uavoran.wire.settings.Settings`.

The xApp reads (environment variable in brackets) the Zenoh settings [UAVORAN_ZENOH_*], its
REST interface and port [UAVORAN_XAPP_HOST, 127.0.0.1; UAVORAN_XAPP_PORT, 8001; 0 picks a
free port] and the most requests one forward pass answers [UAVORAN_XAPP_MAX_BATCH, 256].
"""

from uavoran.wire.settings import Settings

__all__ = ["Settings"]
