"""``python -m services.near_rt_ric``: run the Near-RT RIC xApp."""

import sys

from services.near_rt_ric.app import main

sys.exit(main())
