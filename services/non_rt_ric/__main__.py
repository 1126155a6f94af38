"""``python -m services.non_rt_ric``: run the Non-RT RIC rApp."""

import sys

from services.non_rt_ric.app import main

if __name__ == "__main__":  # training workers are spawned: they must not run the service
    sys.exit(main())
