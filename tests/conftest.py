"""Shared test setup: a private radio-map cache per test session."""

import os
import tempfile

os.environ.setdefault("UAVORAN_CACHE_DIR", tempfile.mkdtemp(prefix="uavoran-test-cache-"))
