"""One frame of the metric-depth video: the network's view above its metric depth, a metres colour
bar, and the frame's scale, pitch and roll written on it (``predict --video-out``)."""

from __future__ import annotations

import numpy as np

# matplotlib, OpenCV imported where used: the command line starts, and the numpy core runs, without
# loading them.

__all__ = ["depth_panel", "PANEL_RANGE_M", "BAR_WIDTH"]

#: The colour map's range in metres (fixed, so colours mean the same distance in every frame).
PANEL_RANGE_M = (3.0, 80.0)
BAR_WIDTH = 96
MIN_WIDTH = 640
_TICKS_M = (3, 5, 10, 20, 80)


def _colour_of_depth(metres: np.ndarray) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8: magma over inverse depth in ``PANEL_RANGE_M`` (NaN black)."""
    from matplotlib import colormaps

    near, far = PANEL_RANGE_M
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (1.0 / metres - 1.0 / far) / (1.0 / near - 1.0 / far)
    valid = np.isfinite(t) & (metres > 0)
    rgb = colormaps["magma"](np.clip(np.where(valid, t, 0.0), 0.0, 1.0))[..., :3]
    rgb[~valid] = 0.0
    return (rgb * 255).astype(np.uint8)


def _text(image: np.ndarray, text: str, origin: tuple[int, int], scale: float = 0.45) -> None:
    import cv2

    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def depth_panel(
    image: np.ndarray,
    metric_depth: np.ndarray | None,
    relative_depth: np.ndarray,
    label: str,
    scale: float,
    pitch_deg: float,
    roll_deg: float,
    reason: str = "",
) -> np.ndarray:
    """(2h + pad, w + BAR_WIDTH, 3) uint8 panel, both sides even (H.264 needs them so).

    ``image`` (h, w, 3) the network's input; ``metric_depth`` (h, w) metres or None (a frame
    without a scale: its relative depth is shown in grey); ``label`` e.g. the frame's time.
    """
    import cv2

    zoom = max(1, round(MIN_WIDTH / relative_depth.shape[1]))  # a small grid is enlarged so text fits
    if zoom > 1:
        grow = lambda a: cv2.resize(a, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST)  # noqa: E731
        image = grow(np.ascontiguousarray(image))
        relative_depth = grow(np.asarray(relative_depth, dtype=np.float32))
        metric_depth = None if metric_depth is None else grow(np.asarray(metric_depth, dtype=np.float32))
    h, w = relative_depth.shape
    if metric_depth is not None:
        depth_rgb = _colour_of_depth(metric_depth)
    else:
        rel = np.asarray(relative_depth, dtype=np.float64)
        finite = np.isfinite(rel) & (rel > 0)
        inv = np.where(finite, 1.0 / np.where(finite, rel, 1.0), 0.0)
        top = np.percentile(inv[finite], 95) if finite.any() else 1.0
        grey = (np.clip(inv / max(top, 1e-12), 0, 1) * 160).astype(np.uint8)
        depth_rgb = np.repeat(grey[..., None], 3, axis=2)
    H, W = 2 * h + (2 * h) % 2, w + BAR_WIDTH + (w + BAR_WIDTH) % 2
    panel = np.zeros((H, W, 3), dtype=np.uint8)
    panel[:h, :w] = image
    panel[h : 2 * h, :w] = depth_rgb
    _colour_bar(panel, x0=w + 8, y0=h + 24, height=h - 32)
    if metric_depth is not None:
        line = f"{label}  scale {scale:.3f}  pitch {pitch_deg:+.2f} deg  roll {roll_deg:+.2f} deg"
    else:
        line = f"{label}  no scale ({reason})"
    _text(panel, line, (6, h + 18))
    _text(panel, "metres", (w + 8, h + 16), 0.4)
    return panel


def _colour_bar(panel: np.ndarray, x0: int, y0: int, height: int) -> None:
    near, far = PANEL_RANGE_M
    # Rows from near (top) to far (bottom), evenly spaced in inverse depth as the colours are.
    inverse = np.linspace(1.0 / near, 1.0 / far, max(height, 2))
    column = _colour_of_depth(1.0 / inverse[:, None])[:, 0]
    panel[y0 : y0 + len(column), x0 : x0 + 16] = column[:, None, :]
    for tick in _TICKS_M:
        row = y0 + int(round((1.0 / near - 1.0 / tick) / (1.0 / near - 1.0 / far) * (len(column) - 1)))
        panel[row, x0 + 16 : x0 + 22] = 255
        _text(panel, f"{tick:g}", (x0 + 24, row + 4), 0.4)
