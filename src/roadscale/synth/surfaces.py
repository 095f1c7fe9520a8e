"""What a ray of the synthetic world can hit, as Cityscapes train ids (the labels the world writes)."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Surface", "LABELS"]


class Surface(IntEnum):
    """Surface kinds; each value is the Cityscapes train id written to the label images (SKY: no hit)."""

    ROAD = 0
    SIDEWALK = 1
    BUILDING = 2
    POLE = 5
    VEGETATION = 8
    CAR = 13
    SKY = 255


#: Cityscapes train ids of the classes the world contains (sky is written as its train id 10).
LABELS = {"road": 0, "sidewalk": 1, "building": 2, "pole": 5, "vegetation": 8, "sky": 10, "car": 13}
