"""Cached, hash-checked weight downloads, exercised with local file:// URLs (no network)."""

import hashlib

import numpy as np
import pytest
from conftest import MODELS, requires_shared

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


@requires_shared
def test_a_bare_road_model_kind_fetches_its_pinned_weights(tmp_path, monkeypatch):
    """``--road-source adas``: the pinned Open Model Zoo files, checked and cached, then loaded.

    The .bin in ../shared is the official file, so its pinned SHA-256 is checked for real here;
    the .xml there is a re-conversion (another digest), so the test pins its own."""
    from dataclasses import replace

    from roadscale.networks.segmentation import load_road_model

    adas = MODELS / "road-segmentation-adas-0001"
    binary = weights.KNOWN_WEIGHTS["adas.bin"]
    official = adas / "road-segmentation-adas-0001.bin"
    monkeypatch.setitem(weights.KNOWN_WEIGHTS, "adas.bin", replace(binary, url=official.as_uri()))
    xml = adas / "road-segmentation-adas-0001.xml"
    monkeypatch.setitem(
        weights.KNOWN_WEIGHTS,
        "adas.xml",
        replace(weights.KNOWN_WEIGHTS["adas.xml"], url=xml.as_uri(), sha256=weights.sha256_of(xml)),
    )
    monkeypatch.setenv("ROADSCALE_CACHE", str(tmp_path))
    said = []
    model = load_road_model("adas", say=said.append)
    assert (tmp_path / "road-segmentation-adas-0001.bin").read_bytes() == official.read_bytes()
    assert len(said) == 2 and "Apache-2.0" in said[0]
    mask = model.road_mask(np.zeros((512, 896, 3), dtype=np.uint8))
    assert mask.shape == (512, 896) and mask.dtype == bool
