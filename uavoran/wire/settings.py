"""Zenoh settings, read from ``UAVORAN_ZENOH_*`` environment variables: the base every
service's settings class builds on (each adds only the variables it reads).

``ZenohSettings()`` reads the environment; keyword arguments override it. List values
(``UAVORAN_ZENOH_CONNECT``, ``UAVORAN_ZENOH_LISTEN``) are comma-separated endpoints or a
JSON list. Variables of other parts of the system are ignored.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal, Self

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

ZenohMode = Literal["peer", "client", "router"]
Endpoints = Annotated[list[str], NoDecode]

ENV_PREFIX = "UAVORAN_"
"""The prefix of every environment variable the system reads."""

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the system's Zenoh router listens and every service connects by default."""


class ZenohSettings(BaseSettings):
    """How a node joins the system's Zenoh network (environment variable in brackets): mode,
    endpoints, user/password authentication, TLS, scouting."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, extra="ignore", use_attribute_docstrings=True
    )

    zenoh_mode: ZenohMode = "client"
    """Zenoh session mode [UAVORAN_ZENOH_MODE]: services are clients of the system's router.
    In ``router`` mode the endpoint defaults swap: listen on ``tcp/127.0.0.1:7447``, connect
    nowhere (unless UAVORAN_ZENOH_LISTEN / UAVORAN_ZENOH_CONNECT say otherwise)."""
    zenoh_connect: Endpoints = Field(default_factory=lambda: [DEFAULT_ROUTER_ENDPOINT])
    """Endpoints to connect to [UAVORAN_ZENOH_CONNECT], e.g. ``tcp/127.0.0.1:7447``."""
    zenoh_listen: Endpoints = Field(default_factory=list)
    """Endpoints to listen on [UAVORAN_ZENOH_LISTEN]; empty: Zenoh's default for the mode
    (a peer on a free port, a client not at all)."""
    zenoh_user: str | None = None
    """User name for Zenoh's user/password authentication [UAVORAN_ZENOH_USER]."""
    zenoh_password: SecretStr | None = None
    """Password for Zenoh's user/password authentication [UAVORAN_ZENOH_PASSWORD]."""
    zenoh_auth_dictionary_file: Path | None = None
    """Router side: ``user:password`` lines accepted [UAVORAN_ZENOH_AUTH_DICTIONARY_FILE]."""
    zenoh_tls_root_ca: Path | None = None
    """CA certificate (PEM) the other side's TLS certificate must be signed by
    [UAVORAN_ZENOH_TLS_ROOT_CA]: a client checks the router's with it, a router under
    mutual TLS its clients'."""
    zenoh_tls_certificate: Path | None = None
    """This node's TLS certificate (PEM) [UAVORAN_ZENOH_TLS_CERTIFICATE]: a router's on its
    ``tls/`` listeners, a client's under mutual TLS."""
    zenoh_tls_private_key: Path | None = None
    """The private key (PEM) of that certificate [UAVORAN_ZENOH_TLS_PRIVATE_KEY]."""
    zenoh_tls_mutual: bool = False
    """Mutual TLS [UAVORAN_ZENOH_TLS_MUTUAL]: the router requires, and a client presents, a
    certificate signed by the root CA; set it on both sides."""
    zenoh_multicast_scouting: bool = False
    """Whether to discover peers by UDP multicast [UAVORAN_ZENOH_MULTICAST_SCOUTING]."""
    zenoh_config_file: Path | None = None
    """A Zenoh JSON5 configuration file the settings above are applied on top of
    [UAVORAN_ZENOH_CONFIG_FILE]."""

    @field_validator("zenoh_connect", "zenoh_listen", mode="before")
    @classmethod
    def _split_endpoints(cls, value: object) -> object:
        """Accept ``"a,b"`` and ``'["a", "b"]'`` as well as a list."""
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                return json.loads(text)
            return [part.strip() for part in text.split(",") if part.strip()]
        return value

    @model_validator(mode="after")
    def _router_endpoints(self) -> Self:
        """In router mode: listen on the router endpoint, connect nowhere, unless told."""
        if self.zenoh_mode == "router":
            if "zenoh_connect" not in self.model_fields_set:
                self.zenoh_connect = []
            if "zenoh_listen" not in self.model_fields_set:
                self.zenoh_listen = [DEFAULT_ROUTER_ENDPOINT]
        return self

    @model_validator(mode="after")
    def _tls_pairs(self) -> Self:
        """A TLS certificate comes with its key; mutual TLS needs both and the root CA."""
        if (self.zenoh_tls_certificate is None) != (self.zenoh_tls_private_key is None):
            raise ValueError(
                "zenoh_tls_certificate and zenoh_tls_private_key go together: set both or neither"
            )
        if self.zenoh_tls_mutual and (
            self.zenoh_tls_certificate is None or self.zenoh_tls_root_ca is None
        ):
            raise ValueError(
                "zenoh_tls_mutual needs zenoh_tls_certificate, zenoh_tls_private_key and "
                "zenoh_tls_root_ca"
            )
        return self
