"""Road segmentation with pretrained networks."""

from .espnet import ESPNet
from .espnetv2 import ESPNetv2Segmentation
from .road import (
    CITYSCAPES_ROAD,
    ROAD_MODEL_KINDS,
    AdasRoad,
    ESPNetRoad,
    ESPNetv2Road,
    SegFormerRoad,
    load_road_model,
)

__all__ = [
    "CITYSCAPES_ROAD",
    "ROAD_MODEL_KINDS",
    "AdasRoad",
    "ESPNet",
    "ESPNetRoad",
    "ESPNetv2Road",
    "ESPNetv2Segmentation",
    "SegFormerRoad",
    "load_road_model",
]
