"""Zenoh sessions from :class:`~uavoran.wire.settings.ZenohSettings`."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import zenoh

from uavoran.wire.errors import WireError
from uavoran.wire.settings import ZenohSettings

log = logging.getLogger(__name__)


TLS = "transport/link/tls"
"""Where Zenoh's TLS settings live in its configuration."""


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    """Set ``key`` to ``value`` (a path becomes its string); ``None`` leaves it as it is."""
    if value is not None:
        config.insert_json5(key, json.dumps(str(value) if isinstance(value, Path) else value))


def zenoh_config(settings: ZenohSettings) -> zenoh.Config:
    """The Zenoh configuration of ``settings``: mode, endpoints, scouting, user/password
    authentication and TLS, applied on top of ``settings.zenoh_config_file`` when one is given.

    The TLS certificate and key serve both directions (``listen_*`` and ``connect_*``): a node
    has one identity, presented on its listeners and, under mutual TLS, to what it connects to.
    """
    if settings.zenoh_config_file is not None:
        config = zenoh.Config.from_file(str(settings.zenoh_config_file))
    else:
        config = zenoh.Config()
    _insert(config, "mode", settings.zenoh_mode)
    _insert(config, "connect/endpoints", settings.zenoh_connect or None)
    _insert(config, "listen/endpoints", settings.zenoh_listen or None)
    _insert(config, "scouting/multicast/enabled", settings.zenoh_multicast_scouting)
    _insert(config, "transport/auth/usrpwd/user", settings.zenoh_user)
    if (password := settings.zenoh_password) is not None:
        _insert(config, "transport/auth/usrpwd/password", password.get_secret_value())
    _insert(config, "transport/auth/usrpwd/dictionary_file", settings.zenoh_auth_dictionary_file)
    _insert(config, f"{TLS}/root_ca_certificate", settings.zenoh_tls_root_ca)
    for side in ("listen", "connect"):
        _insert(config, f"{TLS}/{side}_certificate", settings.zenoh_tls_certificate)
        _insert(config, f"{TLS}/{side}_private_key", settings.zenoh_tls_private_key)
    if settings.zenoh_tls_mutual:
        _insert(config, f"{TLS}/enable_mtls", True)
    return config


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """Open a Zenoh session; a :class:`WireError` saying where it tried if that fails."""
    try:
        session = zenoh.open(zenoh_config(settings))
    except zenoh.ZError as exc:
        raise WireError(
            f"cannot open a Zenoh {settings.zenoh_mode} session (connect "
            f"{settings.zenoh_connect}, listen {settings.zenoh_listen}): {exc}"
        ) from exc
    log.info(
        "zenoh %s session %s (connect %s, listen %s)",
        settings.zenoh_mode,
        session.zid(),
        settings.zenoh_connect,
        settings.zenoh_listen,
    )
    return session
