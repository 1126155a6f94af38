"""Access to the Zenoh router, on real loopback sessions built by ``open_session``:
user/password authentication against a dictionary file, and TLS (server-authenticated and
mutual) with certificates made by ``scripts/zenoh_tls_certs.sh``.

How Zenoh 1.x refuses: a client whose credentials (none, a wrong user, a wrong password) the
router does not accept cannot open its session at all (``zenoh.open`` fails, "Unable to connect
to any of [...]"); a peer's session opens, but it is connected to nothing and exchanges no data.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
import zenoh

from tests.support.loopback import client_settings, collect, free_endpoint, wait_until, zenoh_router
from uavoran.wire import codec, keys
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Telemetry
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

ROOT = Path(__file__).resolve().parents[3]
USER, PASSWORD = "uav", "s3cret"
REFUSED = "cannot open a Zenoh client session"


@pytest.fixture
def dictionary(tmp_path: Path) -> Path:
    """A user/password dictionary file of two users."""
    path = tmp_path / "users.txt"
    path.write_text(f"{USER}:{PASSWORD}\nsdl:other\n")
    return path


def exchanges_telemetry(sender: zenoh.Session, receiver: zenoh.Session) -> bool:
    """Whether a Telemetry sample put by ``sender`` reaches a subscriber of ``receiver``."""
    received = collect(receiver, keys.uav_telemetry(keys.ANY), Telemetry)
    publisher = sender.declare_publisher(keys.uav_telemetry("u1"))
    try:
        if not wait_until(lambda: publisher.matching_status.matching, timeout_s=2):
            return False
        codec.put(sender, keys.uav_telemetry("u1"), Telemetry(uav_id="u1", step=7))
        return wait_until(lambda: [t.step for t in received] == [7], timeout_s=5)
    finally:
        publisher.undeclare()


def test_the_right_user_and_password_open_a_session_that_exchanges_data(
    dictionary: Path,
) -> None:
    with zenoh_router(zenoh_auth_dictionary_file=dictionary) as (_router, endpoint):
        good = client_settings(endpoint, zenoh_user=USER, zenoh_password=PASSWORD)
        with open_session(good) as sender, open_session(good) as receiver:
            assert sender.info.routers_zid()
            assert exchanges_telemetry(sender, receiver)


@pytest.mark.parametrize(
    "credentials",
    [
        {},
        {"zenoh_user": USER, "zenoh_password": "wrong"},
        {"zenoh_user": "x", "zenoh_password": PASSWORD},
    ],
    ids=["none", "wrong-password", "unknown-user"],
)
def test_a_client_without_valid_credentials_cannot_open_a_session(
    dictionary: Path, credentials: dict[str, str]
) -> None:
    router = zenoh_router(zenoh_auth_dictionary_file=dictionary)
    with router as (_router, endpoint), pytest.raises(WireError, match=REFUSED):
        open_session(client_settings(endpoint, **credentials))


def test_a_peer_with_a_wrong_password_is_connected_to_nothing(dictionary: Path) -> None:
    with zenoh_router(zenoh_auth_dictionary_file=dictionary) as (_router, endpoint):
        good = client_settings(endpoint, zenoh_user=USER, zenoh_password=PASSWORD)
        bad = ZenohSettings(
            zenoh_mode="peer", zenoh_connect=[endpoint], zenoh_user=USER, zenoh_password="wrong"
        )
        with open_session(good) as receiver, open_session(bad) as peer:
            received = collect(receiver, keys.uav_telemetry(keys.ANY), Telemetry)
            assert (peer.info.routers_zid(), peer.info.peers_zid()) == ([], [])
            for step in range(10):
                codec.put(peer, keys.uav_telemetry("u1"), Telemetry(uav_id="u1", step=step))
            time.sleep(0.5)  # (give a sample that should not arrive the time to arrive)
            assert received == []


def test_credentials_are_refused_by_a_router_without_a_dictionary() -> None:
    """Both sides must agree: a client offering a user/password cannot open a session on a
    router that has no dictionary (so ``uavoran up`` writes one for its embedded router)."""
    with zenoh_router() as (_router, endpoint), pytest.raises(WireError, match=REFUSED):
        open_session(client_settings(endpoint, zenoh_user=USER, zenoh_password=PASSWORD))


# --- TLS ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A CA, a router certificate for localhost/127.0.0.1 and a client certificate."""
    if shutil.which("openssl") is None or shutil.which("bash") is None:
        pytest.skip("needs openssl and bash to make certificates")
    directory = tmp_path_factory.mktemp("certs")
    script = ROOT / "scripts" / "zenoh_tls_certs.sh"
    subprocess.run(["bash", str(script), str(directory)], check=True, capture_output=True)
    return directory


def tls_router(certs: Path, **overrides: Any) -> tuple[ZenohSettings, str]:
    """Settings of a router listening on a free ``tls/127.0.0.1`` port with its certificate."""
    endpoint = free_endpoint().replace("tcp/", "tls/", 1)
    settings = ZenohSettings(
        zenoh_mode="router",
        zenoh_listen=[endpoint],
        zenoh_tls_certificate=certs / "router.pem",
        zenoh_tls_private_key=certs / "router.key",
        **overrides,
    )
    return settings, endpoint


def test_tls_client_trusting_the_ca_exchanges_data_and_one_that_does_not_is_refused(
    certs: Path,
) -> None:
    router, endpoint = tls_router(certs)
    with open_session(router):
        trusting = client_settings(endpoint, zenoh_tls_root_ca=certs / "ca.pem")
        with open_session(trusting) as sender, open_session(trusting) as receiver:
            assert exchanges_telemetry(sender, receiver)
        with pytest.raises(WireError, match=REFUSED):
            open_session(client_settings(endpoint))  # the router's CA is not a public one


def test_mutual_tls_requires_a_client_certificate_signed_by_the_ca(certs: Path) -> None:
    router, endpoint = tls_router(certs, zenoh_tls_root_ca=certs / "ca.pem", zenoh_tls_mutual=True)
    with open_session(router):
        with pytest.raises(WireError, match=REFUSED):
            open_session(client_settings(endpoint, zenoh_tls_root_ca=certs / "ca.pem"))
        mutual = client_settings(
            endpoint,
            zenoh_tls_root_ca=certs / "ca.pem",
            zenoh_tls_certificate=certs / "client.pem",
            zenoh_tls_private_key=certs / "client.key",
            zenoh_tls_mutual=True,
        )
        with open_session(mutual) as sender, open_session(mutual) as receiver:
            assert exchanges_telemetry(sender, receiver)


def test_tls_and_user_password_together(certs: Path, dictionary: Path) -> None:
    router, endpoint = tls_router(certs, zenoh_auth_dictionary_file=dictionary)
    with open_session(router):
        tls = {"zenoh_tls_root_ca": certs / "ca.pem"}
        with open_session(
            client_settings(endpoint, zenoh_user=USER, zenoh_password=PASSWORD, **tls)
        ) as session:
            assert session.info.routers_zid()
        with pytest.raises(WireError, match=REFUSED):
            open_session(client_settings(endpoint, **tls))
