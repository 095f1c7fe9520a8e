"""Pretrained weights: a local path, or a cached, hash-checked download of a pinned public release.

Tests never download (they use ``file://`` URLs). A user with internet can write
``--road-source espnetv2`` (no path) or ``--depth-model mono_640x192`` to fetch the
public weights once into the cache (``$ROADSCALE_CACHE``, default
``~/.cache/roadscale``); every file is checked against the digest its publisher
pinned (SHA-256, or the MD5 Monodepth2's own downloader checks) before use, so a
corrupted or substituted download is refused, never loaded. The weights' licence is
printed when they are first downloaded.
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

__all__ = [
    "KnownWeights",
    "KNOWN_WEIGHTS",
    "DEPTH_RELEASES",
    "cache_dir",
    "fetch_road_weights",
    "fetch_weights",
    "sha256_of",
]


@dataclass(frozen=True)
class KnownWeights:
    """One published file: its name in the cache, its pinned URL and digest, its licence."""

    filename: str
    url: str
    sha256: str | None = None
    md5: str | None = None
    licence: str = ""

    def check(self, path: str | os.PathLike) -> str | None:
        """None if ``path`` has the pinned digest, else a description of the mismatch."""
        algorithm, expected = ("sha256", self.sha256) if self.sha256 else ("md5", self.md5)
        digest = _digest(path, algorithm)
        return (
            None
            if digest == expected
            else f"{algorithm.upper()} {digest[:16]}..., expected {expected[:16]}..."
        )


_OMZ = "https://download.01.org/opencv/2021/openvinotoolkit/2021.1/open_model_zoo/models_bin/2/"
_ADAS_LICENCE = "road-segmentation-adas-0001: Intel Open Model Zoo, Apache-2.0"
_MD2 = "https://storage.googleapis.com/niantic-lon-static/research/monodepth2/"
MONODEPTH2_LICENCE = (
    "Monodepth2 weights (Niantic): the Monodepth2 licence, non-commercial use only; see "
    "https://github.com/nianticlabs/monodepth2/blob/master/LICENSE"
)
#: Monodepth2's published models: (name, URL-quoted name, MD5 pinned by Monodepth2's own
#: ``download_model_if_doesnt_exist``; the publisher gives no SHA-256).
_MONODEPTH2_RELEASES = (
    ("mono_640x192", "mono_640x192", "a964b8356e08a02d009609d9e3928f7c"),
    ("stereo_640x192", "stereo_640x192", "3dfb76bcff0786e4ec07ac00f658dd07"),
    ("mono+stereo_640x192", "mono%2Bstereo_640x192", "c024d69012485ed05d7eaa9617a96b81"),
    ("mono_no_pt_640x192", "mono_no_pt_640x192", "9c2f071e35027c895a4728358ffc913a"),
    ("stereo_no_pt_640x192", "stereo_no_pt_640x192", "41ec2de112905f85541ac33a854742d1"),
    ("mono+stereo_no_pt_640x192", "mono%2Bstereo_no_pt_640x192", "46c3b824f541d143a45c37df65fbab0a"),
    ("mono_1024x320", "mono_1024x320", "0ab0766efdfeea89a0d9ea8ba90e1e63"),
    ("stereo_1024x320", "stereo_1024x320", "afc2f2126d70cf3fdf26b550898b501a"),
    ("mono+stereo_1024x320", "mono%2Bstereo_1024x320", "cdc5fc9b23513c07d5b19235d9ef08f7"),
)
#: Depth checkpoints by name: a zip of encoder.pth and depth.pth (``networks.downloads``).
DEPTH_RELEASES = {
    name: KnownWeights(f"{name}.zip", f"{_MD2}{quoted}.zip", md5=md5, licence=MONODEPTH2_LICENCE)
    for name, quoted, md5 in _MONODEPTH2_RELEASES
}


#: The public releases the road models were trained and published in (pinned commits).
KNOWN_WEIGHTS = {
    "espnetv2": KnownWeights(
        "espnetv2_s_2.0_city_1024x512.pth",
        "https://github.com/sacmehta/EdgeNets/raw/2b232d3f7fb60658755dad1ebca0ffc895cc795e/"
        "model/segmentation/model_zoo/espnetv2/espnetv2_s_2.0_city_1024x512.pth",
        "a72d59699801c7ce8e8b89a53af9097eaaa60dc12180ecde86fd700ba1222fe8",
        licence="ESPNetv2 (EdgeNets): MIT",
    ),
    "espnet": KnownWeights(
        "espnet_p_2_q_8.pth",
        "https://github.com/sacmehta/ESPNet/raw/afe71c38edaee3514ca44e0adcafdf36109bf437/"
        "pretrained/decoder/espnet_p_2_q_8.pth",
        "343b0e77e8545d36113c4f3efbf1ee349256f25c97c9f9d5ddefe45f2f49763e",
        licence="ESPNet: MIT",
    ),
    # Open Model Zoo's model.yml pins these URLs and SHA-256s (the .bin is the file in ../shared).
    "adas.xml": KnownWeights(
        "road-segmentation-adas-0001.xml",
        f"{_OMZ}road-segmentation-adas-0001/FP32/road-segmentation-adas-0001.xml",
        "a881ce1541e4f4caf2f15af0d294284928f0fbad4c9f35adef3fe6082a2ce6ad",
        licence=_ADAS_LICENCE,
    ),
    "adas.bin": KnownWeights(
        "road-segmentation-adas-0001.bin",
        f"{_OMZ}road-segmentation-adas-0001/FP32/road-segmentation-adas-0001.bin",
        "8c70f026c4e340a191a9a02c1b4c55aea112f1e35965362b1a87a8b949cb6e51",
        licence=_ADAS_LICENCE,
    ),
}


def cache_dir() -> Path:
    return Path(os.environ.get("ROADSCALE_CACHE", Path.home() / ".cache" / "roadscale"))


def _digest(path: str | os.PathLike, algorithm: str) -> str:
    digest = hashlib.new(algorithm)
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def sha256_of(path: str | os.PathLike) -> str:
    return _digest(path, "sha256")


def fetch_weights(
    name: str,
    url: str | None = None,
    cache: str | os.PathLike | None = None,
    known: KnownWeights | None = None,
    say=None,
) -> Path:
    """Path of the cached weights ``name``, downloading them first if they are not cached.

    ``url`` overrides the known address (a mirror, or ``file://`` for tests); ``known``
    gives the file's entry directly instead of ``KNOWN_WEIGHTS[name]``; ``say(text)`` is told
    the licence when the file is downloaded. Raises InputError on an unknown name, a failed
    download or a digest mismatch (the bad file is removed; nothing unverified stays in the cache).
    """
    if known is None:
        if name not in KNOWN_WEIGHTS:
            raise InputError(f"no known weights called {name!r}; known: {', '.join(KNOWN_WEIGHTS)}")
        known = KNOWN_WEIGHTS[name]
    folder = Path(cache) if cache is not None else cache_dir()
    target = folder / known.filename
    if target.is_file():
        if known.check(target) is None:
            return target
        target.unlink()  # a damaged cache entry: fetch it again
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{known.filename}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url or known.url, timeout=60) as response:
            shutil.copyfileobj(response, out)
        mismatch = known.check(tmp)
        if mismatch is not None:
            raise InputError(
                f"downloaded {known.filename} has {mismatch}: refused (pass the weights' local path instead)"
            )
        os.replace(tmp, target)
        if say is not None and known.licence:
            say(f"downloaded {known.filename} into {folder}; licence: {known.licence}")
    except OSError as exc:
        raise InputError(
            f"could not download {known.filename} ({exc.__class__.__name__}: {exc}); "
            "pass the weights' local path instead"
        ) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def fetch_road_weights(kind: str, cache: str | os.PathLike | None = None, say=None) -> Path:
    """The cached public weights of a road model kind (``espnetv2``, ``espnet``, ``adas``: the .xml,
    its .bin beside it), downloaded and checked first if needed."""
    if kind == "adas":
        fetch_weights("adas.bin", cache=cache, say=say)
        return fetch_weights("adas.xml", cache=cache, say=say)
    return fetch_weights(kind, cache=cache, say=say)
