"""Near-RT RIC xApp: greedy UAV actions of the latest model of a scenario (or a named model),
served on the Zenoh queryable ``oran/v1/xapp/action`` and by a REST API (FastAPI), batched
into one forward pass per model under load, hot-reloaded on ``oran/v1/registry/events``.
See ``docs/services.md`` and ``docs/wire.md``.

Entry points: :class:`~services.near_rt_ric.app.NearRtRic`,
:func:`~services.near_rt_ric.app.main` (until SIGINT/SIGTERM).
"""
