"""The quantities every part of roadscale shares, each defined here once and imported.

| name | value | what it is |
| --- | --- | --- |
| ``NOMINAL_CAMERA_HEIGHT`` | 1.65 m | KITTI's camera height; the default wherever a camera gives none |
| ``CAMERA_HEIGHT_RANGE`` | 0.05-10 m | heights a camera (and the calibrator) accepts |
| ``MOUNTING_LIMIT_DEG`` | 45 deg | the largest mounting pitch or roll to the road a camera may have |
| ``ROAD_MAX_DISTANCE`` | 30 m | the paper's flat-road window: Z < 30 m ... |
| ``ROAD_MAX_LATERAL`` | 3 m | ... and abs(X) < 3 m |

No dependencies, so the numpy core, the networks and the command line all import it.
"""

from __future__ import annotations

__all__ = [
    "NOMINAL_CAMERA_HEIGHT",
    "CAMERA_HEIGHT_RANGE",
    "MOUNTING_LIMIT_DEG",
    "ROAD_MAX_DISTANCE",
    "ROAD_MAX_LATERAL",
]

#: KITTI's camera height above the road (metres): the paper's h, and the default of every camera
#: that does not give its own.
NOMINAL_CAMERA_HEIGHT = 1.65
#: The camera heights accepted (metres): from a robot's 5 cm to a truck's cab; a height given in
#: centimetres (165) is refused.
CAMERA_HEIGHT_RANGE = (0.05, 10.0)
#: The largest mounting pitch or roll (degrees) a camera may have to the road: beyond it the road
#: is no longer ahead of the camera (the flat-road window and the plane's expected normal).
MOUNTING_LIMIT_DEG = 45.0
#: The paper's flat-road window (metres): road points with Z below this ...
ROAD_MAX_DISTANCE = 30.0
#: ... and abs(X) below this.
ROAD_MAX_LATERAL = 3.0
