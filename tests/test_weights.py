"""Cached, hash-checked weight downloads, exercised with local file:// URLs (no network)."""

import hashlib

import pytest

from roadscale.io import InputError
from roadscale.networks import weights


def test_download_is_cached_and_hash_checked(tmp_path, monkeypatch):
    payload = b"pretend these are weights"
    source = tmp_path / "remote.pth"
    source.write_bytes(payload)
    known = weights.KnownWeights("w.pth", source.as_uri(), hashlib.sha256(payload).hexdigest())
    monkeypatch.setitem(weights.KNOWN_WEIGHTS, "test", known)
    cache = tmp_path / "cache"
    path = weights.fetch_weights("test", cache=cache)
    assert path == cache / "w.pth" and path.read_bytes() == payload
    source.unlink()  # served from the cache from now on
    assert weights.fetch_weights("test", cache=cache) == path


def test_a_wrong_hash_is_refused_and_nothing_stays(tmp_path, monkeypatch):
    source = tmp_path / "remote.pth"
    source.write_bytes(b"tampered")
    monkeypatch.setitem(
        weights.KNOWN_WEIGHTS, "test", weights.KnownWeights("w.pth", source.as_uri(), "0" * 64)
    )
    cache = tmp_path / "cache"
    with pytest.raises(InputError, match="refused"):
        weights.fetch_weights("test", cache=cache)
    assert list(cache.iterdir()) == []


def test_unreachable_source_and_unknown_name(tmp_path):
    with pytest.raises(InputError, match="could not download"):
        weights.fetch_weights("espnetv2", url=(tmp_path / "missing").as_uri(), cache=tmp_path)
    with pytest.raises(InputError, match="no known weights"):
        weights.fetch_weights("resnet9000")
