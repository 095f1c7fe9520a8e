"""Road segmentation with pretrained networks."""

from .espnetv2 import ESPNetv2Segmentation
from .road import CITYSCAPES_ROAD, ROAD_MODEL_KINDS, ESPNetv2Road, load_road_model

__all__ = ["CITYSCAPES_ROAD", "ESPNetv2Road", "ESPNetv2Segmentation", "ROAD_MODEL_KINDS", "load_road_model"]
