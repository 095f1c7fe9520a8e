"""The road-source option of every verb: checked before models load, then loaded."""

from __future__ import annotations

from ..road_spec import BUILTIN_ROAD_SOURCES, RoadSpec, parse_road_spec


def check_road_spec(
    spec: str | None, option: str = "--road-source", allow: tuple[str, ...] = BUILTIN_ROAD_SOURCES
) -> RoadSpec | None:
    return None if spec is None else parse_road_spec(spec, option, allow)


def road_source_of(spec: str, camera_height: float, device: str = "cpu"):
    """The ground detector for 'ground', else the road segmentation network ``KIND:PATH[@HxW]``."""
    if spec == "ground":
        from ..ground import GroundDetector

        return GroundDetector(camera_height=camera_height)
    from ..networks.segmentation import load_road_model

    return load_road_model(spec, device=device)
