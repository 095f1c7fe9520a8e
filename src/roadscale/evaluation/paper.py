"""The paper's published numbers (McCraith et al., KITTI Eigen test split, Monodepth2 ResNet-18)."""

from __future__ import annotations

#: Table 1 rows (Abs Rel, Sq Rel, RMSE, RMSE log, a1, a2, a3), keyed by roadscale's row names.
TABLE1 = {
    "gt_single_train": (0.125, 0.942, 5.045, 0.208, 0.840, 0.953, 0.979),
    "gt_single_test": (0.126, 0.952, 4.999, 0.204, 0.848, 0.954, 0.980),
    "fixed_plane": (0.132, 1.073, 5.035, 0.203, 0.860, 0.954, 0.977),
    "road": (0.113, 0.916, 4.974, 0.199, 0.857, 0.945, 0.968),
    "gt_median": (0.115, 0.903, 4.863, 0.193, 0.877, 0.959, 0.981),
}

#: Table 3: Abs Rel of the road method against the max distance (width 3 m).
ABLATION_DISTANCE = {
    6: 0.338,
    10: 0.120,
    15: 0.116,
    20: 0.115,
    25: 0.117,
    30: 0.114,
    40: 0.116,
    60: 0.115,
    80: 0.116,
}

#: Table 4: Abs Rel of the road method against the max lateral distance (distance 30 m).
ABLATION_LATERAL = {0.5: 0.119, 1: 0.116, 2: 0.114, 3: 0.113, 4: 0.115, 5: 0.114, 10: 0.116, 15: 0.116}

ROW_LABELS = {
    "raw": "raw network output (scale 1)",
    "gt_single_train": "(a) GT single scale, training set",
    "gt_single_test": "(b) GT single scale, test set",
    "fixed_plane": "(c) fixed road plane (flat, at h)",
    "road": "(d) ours: fitted road plane",
    "gt_median": "per-frame GT median scaling (Monodepth2)",
}
