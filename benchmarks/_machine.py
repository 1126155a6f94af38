"""Machine facts printed with every benchmark."""

import os
import platform
from datetime import UTC, datetime

import numpy as np


def machine() -> dict:
    """Platform, CPU count, Python and numpy versions, and the UTC date."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
    }
