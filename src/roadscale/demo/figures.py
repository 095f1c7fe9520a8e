"""The demo's figures: per-frame scales, the qualitative comparison, and one frame's road plane in 3D.

Every function draws from arrays and numbers the caller passes and returns
PNG bytes, so the report can embed them and the tests can check them.
"""

from __future__ import annotations

import io
import math

import numpy as np

# matplotlib imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["scale_figure", "qualitative_figure", "road_plane_figure", "dilate_sparse"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    _pyplot().close(fig)
    return buffer.getvalue()


def _nan(values) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in values], dtype=float)


def scale_figure(
    true_scale,
    road_scale,
    oracle_scale,
    single_scale: float,
    road_label: str,
    oracle_label: str,
    abs_rel: dict[str, list[float]],
    title: str = "",
) -> bytes:
    """Figure 1 of the paper for the demo's frames, with each frame's Abs Rel below it.

    Args:
        true_scale: (N,) per-frame GT median scale (NaN where missing).
        road_scale, oracle_scale: (N,) the road method's scale with each road source (NaN: failed).
        single_scale: the one GT scale of the whole sequence.
        abs_rel: label -> (N,) per-frame Abs Rel of that row (NaN where not evaluated).
    """
    plt = _pyplot()
    true_scale, road_scale, oracle_scale = _nan(true_scale), _nan(road_scale), _nan(oracle_scale)
    x = np.arange(len(true_scale))
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(10, 6), dpi=110, sharex=True, gridspec_kw={"height_ratios": [3, 2]}
    )
    top.plot(x, true_scale, "-", color="0.25", lw=1.4, label="true scale (per-frame GT median)")
    top.plot(x, road_scale, "o", ms=3.4, color="tab:red", label=f"ours: {road_label}")
    top.plot(x, oracle_scale, "+", ms=5, color="tab:purple", label=f"ours: {oracle_label}")
    failed = ~np.isfinite(road_scale) & np.isfinite(true_scale)
    if failed.any():
        top.plot(x[failed], true_scale[failed], "x", color="tab:blue", ms=6, label="ours failed (no scale)")
    if math.isfinite(single_scale):
        top.axhline(
            single_scale, color="tab:green", ls="--", lw=1, label=f"single GT scale {single_scale:.2f}"
        )
    top.set_ylabel("scale (m per network unit)")
    top.set_title(title or "Per-frame scale")
    top.legend(fontsize=8, loc="best")
    top.grid(alpha=0.3)
    colours = ("0.25", "tab:red", "tab:purple", "tab:green", "tab:orange")
    for (label, values), colour in zip(abs_rel.items(), colours, strict=False):
        bottom.plot(x, _nan(values), "-", lw=1.1, color=colour, label=label)
    bottom.set_ylabel("Abs Rel")
    bottom.set_xlabel("frame")
    bottom.legend(fontsize=8, loc="best")
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def dilate_sparse(depth: np.ndarray, radius: int = 1) -> np.ndarray:
    """Sparse depth with each point grown to a (2r+1)^2 square, for display (nearest point wins)."""
    depth = np.asarray(depth, dtype=np.float64)
    out = np.where(depth > 0, depth, np.inf)
    h, w = depth.shape
    padded = np.pad(out, radius, constant_values=np.inf)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            out = np.minimum(out, padded[radius + dy : radius + dy + h, radius + dx : radius + dx + w])
    return np.where(np.isfinite(out), out, 0.0)


def qualitative_figure(
    image: np.ndarray, panels: list[tuple[str, np.ndarray]], vmax: float, title: str = ""
) -> bytes:
    """The input image and depth maps in one colour scale (metres), with one colour bar.

    Args:
        image: (H, W, 3) uint8 input.
        panels: (title, (H, W) depth in metres; <= 0 or NaN = no value) for each map.
        vmax: the top of the colour scale, metres (0 is the bottom).
    """
    plt = _pyplot()
    cells = [("input image", None)] + list(panels)
    rows = math.ceil(len(cells) / 2)
    h, w = image.shape[:2]
    fig_w = 13.0
    fig, axes = plt.subplots(
        rows, 2, figsize=(fig_w, rows * (fig_w / 2) * h / w + 0.9), dpi=110, squeeze=False
    )
    cmap = plt.get_cmap("turbo").with_extremes(bad="0.15")
    shown = None
    for ax, (name, depth) in zip(axes.ravel(), cells, strict=False):
        if depth is None:
            ax.imshow(image)
        else:
            values = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
            shown = ax.imshow(values, cmap=cmap, vmin=0.0, vmax=vmax, interpolation="nearest")
        ax.set_title(name, fontsize=9)
        ax.axis("off")
    for ax in axes.ravel()[len(cells) :]:
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.92, 1))
    bar_ax = fig.add_axes((0.93, 0.08, 0.015, 0.82))
    bar = fig.colorbar(shown, cax=bar_ax)
    bar.set_label("depth (m)")
    return _png(fig)


def road_plane_figure(
    points: np.ndarray,
    normal: np.ndarray,
    offset: float,
    inliers: np.ndarray,
    true_plane: tuple[np.ndarray, float] | None = None,
    title: str = "",
    max_points: int = 4000,
) -> bytes:
    """One frame's road points (metres, camera frame) and the plane fitted to them, in 3D.

    Args:
        points: (N, 3) camera-frame points (X right, Y down, Z forward), metres.
        normal, offset: the fitted plane n . p = d (metres).
        inliers: (N,) bool, the fit's inliers.
        true_plane: (normal, offset) of the true road, drawn as a wireframe, or None.
    """
    plt = _pyplot()
    points = np.asarray(points, dtype=float)
    inliers = np.asarray(inliers, dtype=bool)
    if len(points) > max_points:
        keep = np.random.default_rng(0).choice(len(points), max_points, replace=False)
        points, inliers = points[keep], inliers[keep]
    fig = plt.figure(figsize=(13, 5.6), dpi=110)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    side = fig.add_subplot(1, 2, 2)
    # Heights are offset - Y: "up" is up, 0 on the fitted road below the camera.
    height = offset - points[:, 1]
    for mask, colour, label in ((inliers, "tab:blue", "inliers"), (~inliers, "tab:red", "outliers")):
        if mask.any():
            style = dict(s=2, c=colour, alpha=0.5, label=f"road points, {label} ({mask.sum()})")
            ax.scatter(points[mask, 0], points[mask, 2], height[mask], **style)
            side.scatter(points[mask, 2], height[mask], **style)
    x_lo, x_hi = np.percentile(points[:, 0], [1, 99]) if len(points) else (-3, 3)
    z_lo, z_hi = np.percentile(points[:, 2], [1, 99]) if len(points) else (4, 30)
    X, Z = np.meshgrid(np.linspace(x_lo, x_hi, 12), np.linspace(z_lo, z_hi, 12))

    def plane_height(n, d, x, z):  # n . (x, Y, z) = d solved for Y, as a height
        return offset - (d - n[0] * x - n[2] * z) / n[1]

    fitted_label = f"fitted plane, {offset:.3f} m below the camera"
    ax.plot_surface(
        X, Z, plane_height(normal, offset, X, Z), color="tab:orange", alpha=0.45, linewidth=0, shade=False
    )
    ax.plot([], [], color="tab:orange", lw=6, alpha=0.5, label=fitted_label)
    z_line = np.linspace(z_lo, z_hi, 50)
    side.plot(z_line, plane_height(normal, offset, 0.0, z_line), color="tab:orange", lw=2, label=fitted_label)
    if true_plane is not None:
        tn, td = np.asarray(true_plane[0]), true_plane[1]
        true_label = f"true road plane, {td:.3f} m below"
        ax.plot_wireframe(
            X, Z, plane_height(tn, td, X, Z), color="0.2", lw=0.6, rstride=2, cstride=2, label=true_label
        )
        side.plot(z_line, plane_height(tn, td, 0.0, z_line), color="0.2", lw=1.2, ls="--", label=true_label)
    ax.set_xlabel("X, right (m)")
    ax.set_ylabel("Z, forward (m)")
    ax.set_zlabel("height (m)", labelpad=12)
    ax.tick_params(axis="z", pad=6)  # else the minus signs run into the tick marks
    ax.view_init(elev=22, azim=-58)
    ax.set_box_aspect((1.0, 2.2, 0.6))  # a road: long, narrow, nearly flat (height exaggerated)
    ax.legend(fontsize=8, loc="upper left")
    side.set_xlabel("Z, forward (m)")
    side.set_ylabel("height (m)")
    side.set_title("side view (planes along X = 0)", fontsize=9)
    side.grid(alpha=0.3)
    side.legend(fontsize=8, loc="best")
    fig.suptitle(title or "Road points and the fitted plane", fontsize=10)
    fig.tight_layout()
    return _png(fig)
