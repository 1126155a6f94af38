"""Zenoh sessions from :class:`~uavoran.wire.settings.Settings`."""

from __future__ import annotations

import json
import logging

import zenoh

from uavoran.wire.errors import WireError
from uavoran.wire.settings import Settings

log = logging.getLogger(__name__)


def zenoh_config(settings: Settings) -> zenoh.Config:
    """The Zenoh configuration of ``settings``: mode, endpoints, scouting and authentication,
    applied on top of ``settings.zenoh_config_file`` when one is given."""
    if settings.zenoh_config_file is not None:
        config = zenoh.Config.from_file(str(settings.zenoh_config_file))
    else:
        config = zenoh.Config()
    config.insert_json5("mode", json.dumps(settings.zenoh_mode))
    if settings.zenoh_connect:
        config.insert_json5("connect/endpoints", json.dumps(settings.zenoh_connect))
    if settings.zenoh_listen:
        config.insert_json5("listen/endpoints", json.dumps(settings.zenoh_listen))
    config.insert_json5("scouting/multicast/enabled", json.dumps(settings.zenoh_multicast_scouting))
    if settings.zenoh_user is not None:
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(settings.zenoh_user))
    if settings.zenoh_password is not None:
        password = settings.zenoh_password.get_secret_value()
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if settings.zenoh_auth_dictionary_file is not None:
        dictionary = str(settings.zenoh_auth_dictionary_file)
        config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(dictionary))
    return config


def open_session(settings: Settings) -> zenoh.Session:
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
