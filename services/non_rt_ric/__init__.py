"""Non-RT RIC rApp: trainings and continual-transfer chains in worker processes, the model
registry (through the Shared Data Layer), demand identification and missions, served as a
REST API (FastAPI, OpenAPI at ``/docs``) and on Zenoh. See ``docs/services.md`` and
``docs/wire.md``.

Entry points: :class:`~services.non_rt_ric.app.NonRtRic` and
:func:`~services.non_rt_ric.app.main` (``python -m services.non_rt_ric``).
"""
