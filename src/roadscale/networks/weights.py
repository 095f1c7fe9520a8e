"""Pretrained road-segmentation weights: a local path, or a cached, hash-checked download.

Tests never download. A user with internet can write ``espnetv2`` (no path) to
fetch the public weights once into the cache (``$ROADSCALE_CACHE``, default
``~/.cache/roadscale``); every file is checked against its SHA-256 before use,
so a corrupted or substituted download is refused, never loaded.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from ..io import InputError

__all__ = ["KnownWeights", "KNOWN_WEIGHTS", "cache_dir", "fetch_weights", "sha256_of"]


@dataclass(frozen=True)
class KnownWeights:
    filename: str
    url: str
    sha256: str


#: The public releases the road models were trained and published in (pinned commits).
KNOWN_WEIGHTS = {
    "espnetv2": KnownWeights(
        "espnetv2_s_2.0_city_1024x512.pth",
        "https://github.com/sacmehta/EdgeNets/raw/2b232d3f7fb60658755dad1ebca0ffc895cc795e/"
        "model/segmentation/model_zoo/espnetv2/espnetv2_s_2.0_city_1024x512.pth",
        "a72d59699801c7ce8e8b89a53af9097eaaa60dc12180ecde86fd700ba1222fe8",
    ),
    "espnet": KnownWeights(
        "espnet_p_2_q_8.pth",
        "https://github.com/sacmehta/ESPNet/raw/afe71c38edaee3514ca44e0adcafdf36109bf437/"
        "pretrained/decoder/espnet_p_2_q_8.pth",
        "343b0e77e8545d36113c4f3efbf1ee349256f25c97c9f9d5ddefe45f2f49763e",
    ),
}


def cache_dir() -> Path:
    return Path(os.environ.get("ROADSCALE_CACHE", Path.home() / ".cache" / "roadscale"))


def sha256_of(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def fetch_weights(name: str, url: str | None = None, cache: str | os.PathLike | None = None) -> Path:
    """Path of the cached weights ``name``, downloading them first if they are not cached.

    ``url`` overrides the known address (a mirror, or ``file://`` for tests).
    Raises InputError on an unknown name, a failed download or a hash mismatch
    (the bad file is removed; nothing unverified stays in the cache).
    """
    if name not in KNOWN_WEIGHTS:
        raise InputError(f"no known weights called {name!r}; known: {', '.join(KNOWN_WEIGHTS)}")
    known = KNOWN_WEIGHTS[name]
    folder = Path(cache) if cache is not None else cache_dir()
    target = folder / known.filename
    if target.is_file():
        if sha256_of(target) == known.sha256:
            return target
        target.unlink()  # a damaged cache entry: fetch it again
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{known.filename}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url or known.url, timeout=60) as response:
            shutil.copyfileobj(response, out)
        digest = sha256_of(tmp)
        if digest != known.sha256:
            raise InputError(
                f"downloaded {known.filename} has SHA-256 {digest[:16]}..., expected {known.sha256[:16]}...: "
                "refused (pass the weights' local path instead)"
            )
        os.replace(tmp, target)
    except OSError as exc:
        raise InputError(
            f"could not download {known.filename} ({exc.__class__.__name__}: {exc}); "
            "pass the weights' local path instead"
        ) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target
