"""``python -m services.shared_data_layer``: run the Shared Data Layer."""

import sys

from services.shared_data_layer.app import main

sys.exit(main())
