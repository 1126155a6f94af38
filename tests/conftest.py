"""Shared test setup: a private radio-map cache and data directory per test session (no test
may touch the user's ``~/.local/share/uavoran``; a test that needs a data directory of its own
names one)."""

import os
import tempfile

os.environ.setdefault("UAVORAN_CACHE_DIR", tempfile.mkdtemp(prefix="uavoran-test-cache-"))
os.environ.setdefault("UAVORAN_DATA_DIR", tempfile.mkdtemp(prefix="uavoran-test-data-"))
