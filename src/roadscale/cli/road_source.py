"""The road-source option of every verb: checked before models load, then loaded."""

from __future__ import annotations

from ..road_spec import BUILTIN_ROAD_SOURCES, RoadSpec, parse_road_spec


def check_road_spec(
    spec: str | None, option: str = "--road-source", allow: tuple[str, ...] = BUILTIN_ROAD_SOURCES
) -> RoadSpec | None:
    return None if spec is None else parse_road_spec(spec, option, allow)


def road_source_of(spec: str, camera_height: float, device: str = "cpu"):
    """The road source an option names (``roadscale.road_sources.road_source_from_spec``)."""
    from ..road_sources import road_source_from_spec

    return road_source_from_spec(spec, camera_height, device)
