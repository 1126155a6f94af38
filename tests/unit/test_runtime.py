"""The REST bearer token: configured, or generated once (owner-only) and kept."""

from __future__ import annotations

from services.non_rt_ric.settings import RappSettings
from services.runtime import API_TOKEN_FILE, api_token


def test_a_configured_token_wins(tmp_path) -> None:
    assert api_token(RappSettings(data_dir=tmp_path, api_token="s3cret"), create=True) == "s3cret"
    assert not (tmp_path / API_TOKEN_FILE).exists()


def test_an_unset_or_empty_token_is_generated_once_and_kept(tmp_path) -> None:
    assert api_token(RappSettings(data_dir=tmp_path)) is None  # nothing generated without create
    first = api_token(RappSettings(data_dir=tmp_path, api_token=""), create=True)
    assert first and len(first) >= 32
    assert (tmp_path / API_TOKEN_FILE).stat().st_mode & 0o777 == 0o600
    assert api_token(RappSettings(data_dir=tmp_path), create=True) == first
    assert api_token(RappSettings(data_dir=tmp_path / "other"), create=True) != first
