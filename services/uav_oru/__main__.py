"""``python -m services.uav_oru``: run one UAV agent until SIGINT/SIGTERM."""

from services.uav_oru.app import main

raise SystemExit(main())
