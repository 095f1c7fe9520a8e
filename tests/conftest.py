import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# Converted networks (ONNX, OpenVINO IR) and downloads go to a cache of the test session's own, never
# the user's; subprocesses inherit it.
os.environ.setdefault("ROADSCALE_CACHE", tempfile.mkdtemp(prefix="roadscale-test-cache-"))
SHARED = Path(os.environ.get("ROADSCALE_SHARED", ROOT.parent / "shared"))
KITTI_RAW = SHARED / "data" / "kitti_raw"
KITTI_OBJECT = SHARED / "data" / "kitti_object" / "training"
MODELS = SHARED / "models"

requires_shared = pytest.mark.skipif(
    not (SHARED / "data").is_dir(),
    reason=f"real KITTI frames and weights not found at {SHARED} (../shared is absent in a user's clone)",
)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
