"""A synthetic driving world with exact ground truth, rendered by closed-form ray casting.

The world is defined once, globally, so every frame sees the same 3D scene:

- the ground is a quadric height field z = q(x, y) (gentle grade, vertical
  curvature and cross-slope: the road near the car is not the camera's level
  plane, which is what makes the road-plane fit matter);
- the road follows a circular arc of signed radius R (a gentle curve): lanes
  with markings, a parking strip with parked cars, kerbs, sidewalks with
  poles and trees, and building facades (vertical cylinders about the arc's
  centre) of varying heights; sky above;
- the car drives along the right lane at a few metres per frame; its body sits
  on the road's tangent plane, with smooth suspension pitch and roll of about
  +-1 deg, and the camera is at height h (1.65 m +- a few cm) along the road
  normal.

Every ray (x, y, 1) of a pixel is cast in closed form against each surface
(quadrics, cylinders, boxes, spheres: quadratic equations), so the depth is
exact: the ray parameter of a hit is the camera Z. Textures are procedural in
world coordinates and shading is Lambertian under a fixed sun (``shading.py``),
so a surface point has the same colour in every frame (photometric
self-supervision works).

World frame: x, y horizontal, z up, metres. Camera frame: X right, Y down, Z forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry.backproject import normalized_coordinates
from ..geometry.intrinsics import MONODEPTH2_KITTI_K_NORMALIZED, intrinsics_from_normalized
from ..geometry.orientation import pitch_roll_from_normal
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..plane import fit_plane_lstsq
from .shading import shade
from .surfaces import LABELS, Surface

__all__ = ["SynthWorld", "CameraState", "SynthFrame", "LABELS"]

TRUCK_HALF_LENGTH = 4.0
ROAD_HALF_WIDTH = 5.25  # two 3.5 m lanes (edge lines at +-3.5 m) and a 1.75 m parking strip each side
SIDEWALK_WIDTH = 3.0
KERB_HEIGHT = 0.15
LANE_OFFSET = -1.75  # the car drives in the right lane


@dataclass(frozen=True)
class CameraState:
    """Where the camera is in frame k, and what is true about it.

    Attributes:
        R_wc: (3, 3) rotation camera -> world (columns: camera X, Y, Z in world).
        p_wc: (3,) camera centre in the world.
        camera_height: distance from the camera to the road's tangent plane below it, metres.
        pitch_deg, roll_deg: camera orientation to that tangent plane (roadscale's signs).
        road_normal_cam: (3,) the tangent plane's down-pointing normal in camera coordinates.
    """

    R_wc: np.ndarray
    p_wc: np.ndarray
    camera_height: float
    pitch_deg: float
    roll_deg: float
    road_normal_cam: np.ndarray

    @property
    def pose(self) -> np.ndarray:
        """(4, 4) camera-to-world transform."""
        T = np.eye(4)
        T[:3, :3] = self.R_wc
        T[:3, 3] = self.p_wc
        return T


@dataclass
class SynthFrame:
    """One rendered frame.

    Attributes:
        rgb: (H, W, 3) uint8.
        depth: (H, W) float32 camera Z in metres, 0 for sky.
        labels: (H, W) uint8 Cityscapes train ids.
        K: (3, 3) intrinsics.
        camera: the CameraState (pose, height, pitch, roll).
        window_plane: (normal (3,), offset) of the least-squares plane of the true
            road surface under the paper's window (|X| < 3 m, 4 m < Z < 30 m ahead),
            in camera coordinates: the plane an ideal road fit would find.
        lidar_depth: (H, W) float32 sparse depth where a 64-beam scanner's rays land.
    """

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    K: np.ndarray
    camera: CameraState
    window_plane: tuple[np.ndarray, float]
    lidar_depth: np.ndarray = field(repr=False, default=None)


def _smallest_positive_root(a, b, c, eps=1e-9):
    """Smallest root > eps of a t^2 + b t + c = 0 per element (NaN if none); handles a ~ 0."""
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = b * b - 4 * a * c
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        # Numerically stable roots.
        qq = -0.5 * (b + np.copysign(sq, b))
        r1 = qq / a
        r2 = c / qq
        lin = np.abs(a) < 1e-12
        r1 = np.where(lin, -c / b, r1)
        r2 = np.where(lin, np.nan, r2)
        r1 = np.where(r1 > eps, r1, np.nan)
        r2 = np.where(r2 > eps, r2, np.nan)
        return np.fmin(r1, r2), np.fmax(r1, r2)


class SynthWorld:
    """A deterministic world for a seed; ``render(k)`` gives frame k of the drive through it.

    Args:
        seed: everything (road shape, objects, motion) follows from it.
        speed: metres per frame along the road.
        camera_height: nominal camera height; each world adds a fixed offset of
            up to +-4 cm (a loaded car) and +-0.5 cm of per-frame jitter.
        length: metres of road populated with objects.
        truck_frames: (start, end): in frames start <= k < end a truck drives ``truck_gap``
            metres ahead in the camera's lane (its rear face that far from the camera), hiding
            the road as a lorry in a queue does; None: no truck (the world is unchanged).
        truck_gap: metres from the camera to the truck's rear face.
        mount_pitch_deg, mount_roll_deg: the camera's fixed mounting orientation on the car
            (pitch > 0 looks down, roll > 0 right side lower), added to the suspension's motion.
    """

    def __init__(
        self,
        seed: int = 0,
        speed: float = 1.0,
        camera_height: float = NOMINAL_CAMERA_HEIGHT,
        length: float = 600.0,
        truck_frames: tuple[int, int] | None = None,
        truck_gap: float = 4.0,
        mount_pitch_deg: float = 0.0,
        mount_roll_deg: float = 0.0,
    ):
        rng = np.random.default_rng(seed)
        self.mount_pitch_deg = float(mount_pitch_deg)
        self.mount_roll_deg = float(mount_roll_deg)
        self.truck_frames = tuple(truck_frames) if truck_frames is not None else None
        self.truck_gap = float(truck_gap)
        self._truck_s: float | None = None
        self.seed = seed
        self.speed = float(speed)
        self.length = float(length)
        sign = rng.choice([-1.0, 1.0])
        self.radius = float(sign * rng.uniform(250.0, 1500.0))  # gentle curve
        self.centre = np.array([0.0, self.radius])
        # Ground quadric z = a x + b y + cxx x^2 + cxy x y + cyy y^2: grade of a few percent,
        # vertical curves (grade changing by ~1-2% per 100 m), cross-slope ~1%.
        self.quad = np.array([
            rng.uniform(-0.03, 0.03), rng.uniform(-0.012, 0.012),
            rng.uniform(-8e-5, 8e-5), rng.uniform(-4e-5, 4e-5), rng.uniform(-2e-4, 2e-4),
        ])  # fmt: skip
        self.height_offset = float(rng.uniform(-0.04, 0.04))
        self.nominal_height = float(camera_height)
        # Smooth motion jitter: sums of sinusoids (frequencies in 1/frame).
        self._jitter = {
            k: (rng.uniform(0.3, 1.0, 3) * amp, rng.uniform(0.02, 0.25, 3), rng.uniform(0, 2 * np.pi, 3))
            for k, amp in (("pitch", 0.6), ("roll", 0.5), ("yaw", 0.2), ("lateral", 0.15), ("height", 0.004))
        }
        self._build_objects(rng)

    # ---- geometry of the road -----------------------------------------------------------------

    def ground_z(self, x, y):
        a, b, cxx, cxy, cyy = self.quad
        return a * x + b * y + cxx * x * x + cxy * x * y + cyy * y * y

    def ground_normal(self, x, y):
        """Unit up-pointing normal of the ground at (x, y), shape (..., 3)."""
        a, b, cxx, cxy, cyy = self.quad
        gx = a + 2 * cxx * x + cxy * y
        gy = b + cxy * x + 2 * cyy * y
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def road_coords(self, x, y):
        """(s, t): arc length along the centreline and signed lateral offset (left > 0)."""
        R = self.radius
        dx, dy = x - self.centre[0], y - self.centre[1]
        rho = np.hypot(dx, dy)
        phi = np.arctan2(dx / R, -dy / R)
        return R * phi, np.sign(R) * (abs(R) - rho)

    def _lateral(self, x, y):
        """Signed lateral offset t only (no arc length: cheaper than road_coords)."""
        return np.sign(self.radius) * (abs(self.radius) - np.hypot(x - self.centre[0], y - self.centre[1]))

    def road_point(self, s, t):
        """(x, y) of arc length s and lateral offset t."""
        R = self.radius
        phi = s / R
        rho = abs(R) - np.sign(R) * t
        direction = np.stack([np.sin(phi), -np.cos(phi)], axis=-1) * np.sign(R)
        return self.centre + rho[..., None] * direction if np.ndim(rho) else self.centre + rho * direction

    def heading(self, s):
        return s / self.radius  # the tangent's angle from the x axis

    def _build_objects(self, rng):
        L = self.length
        self.buildings = []  # per side: (s_starts, heights, colour seeds)
        for _side in (1.0, -1.0):
            s, starts, heights, seeds = -60.0, [], [], []
            while s < L + 60:
                starts.append(s)
                heights.append(rng.uniform(6.0, 22.0))
                seeds.append(int(rng.integers(0, 1 << 20)))
                s += rng.uniform(8.0, 30.0)
            self.buildings.append((np.array(starts), np.array(heights), np.array(seeds)))
        cars = []
        for side in (1.0, -1.0):
            s = rng.uniform(2.0, 10.0)
            while s < L:
                if rng.random() < 0.75:
                    cars.append(
                        (
                            s,
                            side * (ROAD_HALF_WIDTH - 1.05),
                            rng.uniform(-0.05, 0.05),
                            rng.uniform(0.05, 0.95, 3),
                        )
                    )
                s += rng.uniform(5.5, 12.0)
        self.cars = cars
        colours = [c[3] for c in cars] + ([(0.85, 0.85, 0.8)] if self.truck_frames else [])
        self.car_colours = np.array(colours, dtype=np.float32).reshape(-1, 3)  # a truck's is last
        self.poles = [
            (s, side * (ROAD_HALF_WIDTH + 0.5))
            for side in (1.0, -1.0)
            for s in np.arange(rng.uniform(0, 20), L, 27.0)
        ]
        self.trees = [
            (s, side * (ROAD_HALF_WIDTH + 1.7))
            for side in (1.0, -1.0)
            for s in np.arange(rng.uniform(5, 30), L, rng.uniform(14, 22))
        ]

    # ---- the camera ------------------------------------------------------------------------

    def _wave(self, name, k):
        amp, freq, phase = self._jitter[name]
        return float(np.sum(amp * np.sin(2 * np.pi * freq * k + phase)))

    def camera(self, k: int) -> CameraState:
        """The camera in frame k (deterministic)."""
        s = self.speed * k
        t = LANE_OFFSET + self._wave("lateral", k)
        x, y = self.road_point(np.asarray(s), np.asarray(t))
        z = self.ground_z(x, y)
        up = self.ground_normal(x, y)
        psi = self.heading(s) + math.radians(self._wave("yaw", k))
        f0 = np.array([math.cos(psi), math.sin(psi), 0.0])
        forward = f0 - (f0 @ up) * up
        forward /= np.linalg.norm(forward)
        left = np.cross(up, forward)
        right = -left
        pitch = math.radians(self._wave("pitch", k) + self.mount_pitch_deg)
        roll = math.radians(self._wave("roll", k) + self.mount_roll_deg)
        # Suspension: pitch (nose down > 0) about the right axis, then roll (right side down > 0).
        fwd_p = math.cos(pitch) * forward - math.sin(pitch) * up
        up_p = math.sin(pitch) * forward + math.cos(pitch) * up
        right_r = math.cos(roll) * right - math.sin(roll) * up_p
        up_r = math.sin(roll) * right + math.cos(roll) * up_p
        R_wc = np.stack([right_r, -up_r, fwd_p], axis=1)
        height = self.nominal_height + self.height_offset + self._wave("height", k)
        p = np.array([x, y, z]) + height * up
        normal_cam = R_wc.T @ (-up)  # down-pointing road normal in camera coordinates
        p_deg, r_deg = pitch_roll_from_normal(normal_cam)
        return CameraState(R_wc, p, float(height), p_deg, r_deg, normal_cam)

    # ---- rendering -------------------------------------------------------------------------

    def render(
        self, k: int, shape: tuple[int, int] = (192, 640), K: np.ndarray | None = None, lidar: bool = True
    ) -> SynthFrame:
        """Render frame k at ``shape`` (H, W) with intrinsics K (default: Monodepth2's KITTI K)."""
        h, w = shape
        if K is None:
            K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, shape)
        cam = self.camera(k)
        ahead = self.truck_frames is not None and self.truck_frames[0] <= k < self.truck_frames[1]
        self._truck_s = self.speed * k + self.truck_gap + TRUCK_HALF_LENGTH if ahead else None
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        x, y = normalized_coordinates(np.asarray(K, dtype=np.float64), u, v)
        rays_cam = np.stack([x, y, np.ones_like(u)], -1)
        d = rays_cam.reshape(-1, 3) @ cam.R_wc.T  # world directions; hit parameter = camera Z
        o = cam.p_wc
        view = (cam, np.asarray(K, dtype=np.float64), (h, w))
        depth, surface, point, normal, extra = self._cast(o, d, view)
        rgb = shade(self, surface, point, normal, extra, d)
        labels = self._labels(surface)
        depth = np.where(surface == Surface.SKY, 0.0, depth)
        frame = SynthFrame(
            rgb=rgb.reshape(h, w, 3),
            depth=depth.reshape(h, w).astype(np.float32),
            labels=labels.reshape(h, w),
            K=np.asarray(K, dtype=np.float64),
            camera=cam,
            window_plane=self._window_plane(cam),
        )
        if lidar:
            frame.lidar_depth = lidar_sample(frame.depth, K)
        return frame

    def _cast(self, o, d, view):
        n = len(d)
        best = np.full(n, np.inf)
        surface = np.full(n, Surface.SKY, dtype=np.uint8)
        extra = np.zeros(n, dtype=np.float64)  # per-surface payload (object id, colour seed)
        normal = np.zeros((n, 3))

        def take(t, kind, nrm=None, payload=None, idx=None):
            """Keep hits at ray parameter t (per ray, or per ray of ``idx``) nearer than the best so far."""
            current = best if idx is None else best[idx]
            hit = np.isfinite(t) & (t < current)
            if not hit.any():
                return
            rows = np.flatnonzero(hit) if idx is None else idx[hit]
            best[rows] = t[hit]
            surface[rows] = kind
            if callable(nrm):  # normals are computed for the winning rays only
                normal[rows] = nrm(hit)
            elif nrm is not None:
                normal[rows] = nrm[hit] if np.ndim(nrm) == 2 else nrm
            if payload is not None:
                extra[rows] = payload[hit] if np.ndim(payload) else payload

        ox, oy, oz = o
        # Road surface and the raised sidewalk (the same quadric lifted by the kerb height): only
        # rays that point downwards, or barely up (the road may climb ahead), can reach them.
        low = np.flatnonzero(d[:, 2] < 0.1)
        dl = d[low]
        a, b, cxx, cxy, cyy = self.quad
        dx, dy, dz = dl[:, 0], dl[:, 1], dl[:, 2]
        A = cxx * dx * dx + cxy * dx * dy + cyy * dy * dy
        B = a * dx + b * dy + 2 * cxx * ox * dx + cxy * (ox * dy + oy * dx) + 2 * cyy * oy * dy - dz
        C0 = self.ground_z(ox, oy) - oz
        outer = ROAD_HALF_WIDTH + SIDEWALK_WIDTH
        for lift, kind, band in (
            (0.0, Surface.ROAD, (0, ROAD_HALF_WIDTH)),
            (KERB_HEIGHT, Surface.SIDEWALK, (ROAD_HALF_WIDTH, outer)),
        ):
            t0, _ = _smallest_positive_root(A, B, C0 + lift)  # z = q + lift
            px, py = ox + t0 * dx, oy + t0 * dy
            lat = np.abs(self._lateral(px, py))
            ok = (lat >= band[0]) & (lat <= band[1])
            take(
                np.where(ok, t0, np.nan),
                kind,
                lambda m, px=px, py=py: self.ground_normal(px[m], py[m]),
                None,
                low,
            )
        # Vertical cylinders about the arc's centre: kerb faces (low rays only) and facades. The
        # camera is between them, so the nearest positive root is the one it can see.
        cx, cy = self.centre
        ex, ey = ox - cx, oy - cy
        for offset, kind in (
            (ROAD_HALF_WIDTH, Surface.SIDEWALK),
            (ROAD_HALF_WIDTH + SIDEWALK_WIDTH, Surface.BUILDING),
        ):
            idx = low if kind == Surface.SIDEWALK else np.arange(len(d))
            dd = d[idx]
            dx, dy, dz = dd[:, 0], dd[:, 1], dd[:, 2]
            Ah = dx * dx + dy * dy
            Bh = 2 * (ex * dx + ey * dy)
            for side_index, side in enumerate((1.0, -1.0)):
                rho = abs(self.radius) - np.sign(self.radius) * side * offset
                t_hit, _ = _smallest_positive_root(Ah, Bh, ex * ex + ey * ey - rho * rho)
                px, py, pz = ox + t_hit * dx, oy + t_hit * dy, oz + t_hit * dz
                above = pz - self.ground_z(px, py)
                if kind == Surface.SIDEWALK:
                    ok = (above >= -0.01) & (above <= KERB_HEIGHT)
                    payload = None
                else:
                    starts, heights, seeds = self.buildings[side_index]
                    ok = (above >= -0.01) & (above <= heights.max())
                    cand = np.flatnonzero(ok)
                    s_hit, _ = self.road_coords(px[cand], py[cand])
                    block = np.clip(np.searchsorted(starts, s_hit, side="right") - 1, 0, len(starts) - 1)
                    ok[cand] = above[cand] <= heights[block]
                    payload = np.zeros(len(dd))
                    payload[cand] = seeds[block]

                def facing(m, px=px, py=py, dd=dd, rho=rho):
                    radial = np.stack([px[m] - cx, py[m] - cy, np.zeros(int(m.sum()))], -1) / rho
                    return radial * -np.sign(np.sum(radial * dd[m], -1, keepdims=True))  # face the camera

                take(np.where(ok, t_hit, np.nan), kind, facing, payload, idx)
        self._cast_objects(o, d, take, view)
        point = o + best[:, None] * d
        return best, surface, point, normal, extra

    def _near(self, items, o, reach=90.0):
        """Indices of the objects from 5 m behind to ``reach`` metres ahead of the camera."""
        s_cam, _ = self.road_coords(o[0], o[1])
        return [i for i, it in enumerate(items) if -5.0 < it[0] - s_cam < reach]

    @staticmethod
    def _rays_seeing(view, corners: np.ndarray) -> np.ndarray | None:
        """Flat indices of the pixels inside the image rectangle that bounds ``corners`` (world, (N, 3)).

        Objects are tested only against the rays that can see them: a far car
        covers a few hundred of the image's pixels, not all of them.
        """
        cam, K, (h, w) = view
        pc = (corners - cam.p_wc) @ cam.R_wc
        if np.all(pc[:, 2] < 0.05):
            return None
        z = np.maximum(pc[:, 2], 0.05)
        u = K[0, 0] * pc[:, 0] / z + K[0, 2]
        v = K[1, 1] * pc[:, 1] / z + K[1, 2]
        u0, u1 = int(max(np.floor(u.min()), 0)), int(min(np.ceil(u.max()) + 1, w))
        v0, v1 = int(max(np.floor(v.min()), 0)), int(min(np.ceil(v.max()) + 1, h))
        if u0 >= u1 or v0 >= v1:
            return None
        return (np.arange(v0, v1)[:, None] * w + np.arange(u0, u1)[None, :]).ravel()

    _UNIT_BOX = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 1)], dtype=np.float64)

    @classmethod
    def _box_corners(cls, centre, half, up_extent):
        """Corners of an upright box of half-width ``half`` from 0.1 m below ``centre`` up ``up_extent``."""
        scale = np.array([half, half, up_extent + 0.1])
        return np.asarray(centre, dtype=np.float64) - [0, 0, 0.1] + cls._UNIT_BOX * scale

    def _cast_objects(self, o, d, take, view):
        # Parked cars: boxes 4.2 x 1.8 x 1.5 m aligned with the road at their position.
        for i in self._near(self.cars, o):
            s, t, yaw, _colour = self.cars[i]
            self._cast_box(o, d, take, view, s, t, yaw, (2.1, 0.9, 1.5), (2.3, 1.6), float(i))
        if self._truck_s is not None:  # the lead truck: 8 x 2.5 x 3.5 m in the camera's lane
            half = (TRUCK_HALF_LENGTH, 1.25, 3.5)
            self._cast_box(
                o, d, take, view, self._truck_s, LANE_OFFSET, 0.0, half, (4.3, 3.6), float(len(self.cars))
            )
        for i in self._near(self.poles, o):
            s, t = self.poles[i]
            self._vertical_cylinder(o, d, s, t, 0.12, 0.0, 6.0, Surface.POLE, take, view)
        for i in self._near(self.trees, o):
            s, t = self.trees[i]
            self._vertical_cylinder(o, d, s, t, 0.22, 0.0, 3.0, Surface.VEGETATION, take, view)
            cx, cy = self.road_point(np.asarray(s), np.asarray(t))
            centre = np.array([cx, cy, self.ground_z(cx, cy) + 4.2])
            idx = self._rays_seeing(view, self._box_corners(centre - [0, 0, 2.0], 2.0, 4.0))
            if idx is None:
                continue
            dd = d[idx]
            e = o - centre
            r1, _ = _smallest_positive_root(np.sum(dd * dd, 1), 2 * dd @ e, e @ e - 2.0**2)
            p = o + np.nan_to_num(r1)[:, None] * dd
            take(r1, Surface.VEGETATION, (p - centre) / 2.0, None, idx)

    def _cast_box(self, o, d, take, view, s, t, yaw, half, bound, payload):
        """An upright box aligned with the road at (s, t) (+ yaw): half length/width and height."""
        cx, cy = self.road_point(np.asarray(s), np.asarray(t))
        cz = self.ground_z(cx, cy)
        idx = self._rays_seeing(view, self._box_corners((cx, cy, cz), *bound))
        if idx is None:
            return
        dd = d[idx]
        psi = self.heading(s) + yaw
        c, sn = math.cos(psi), math.sin(psi)
        rel = np.array([o[0] - cx, o[1] - cy, o[2] - cz])
        # Into the box frame (x along the car, y across, z up).
        ol = np.array([c * rel[0] + sn * rel[1], -sn * rel[0] + c * rel[1], rel[2]])
        dl = np.stack([c * dd[:, 0] + sn * dd[:, 1], -sn * dd[:, 0] + c * dd[:, 1], dd[:, 2]], -1)
        lo, hi = np.array([-half[0], -half[1], 0.0]), np.array([half[0], half[1], half[2]])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - ol) / dl
            t2 = (hi - ol) / dl
        near_t = np.minimum(t1, t2)
        tmin = np.nanmax(near_t, axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmin > 1e-6)
        axis = np.argmax(np.nan_to_num(near_t, nan=-np.inf), axis=1)
        nl = np.zeros_like(dl)
        rows = np.arange(len(dl))
        nl[rows, axis] = -np.sign(dl[rows, axis])
        nw = np.stack([c * nl[:, 0] - sn * nl[:, 1], sn * nl[:, 0] + c * nl[:, 1], nl[:, 2]], -1)
        take(np.where(hit, tmin, np.nan), Surface.CAR, nw, np.full(len(dd), payload), idx)

    def _vertical_cylinder(self, o, d, s, t, radius, z0, z1, kind, take, view):
        cx, cy = self.road_point(np.asarray(s), np.asarray(t))
        base = self.ground_z(cx, cy)
        idx = self._rays_seeing(view, self._box_corners((cx, cy, base + z0), radius, z1 - z0))
        if idx is None:
            return
        dd = d[idx]
        ex, ey = o[0] - cx, o[1] - cy
        r1, _ = _smallest_positive_root(
            dd[:, 0] ** 2 + dd[:, 1] ** 2,
            2 * (ex * dd[:, 0] + ey * dd[:, 1]),
            ex * ex + ey * ey - radius * radius,
        )
        z = o[2] + r1 * dd[:, 2] - base
        ok = (z >= z0) & (z <= z1)
        p = o + np.nan_to_num(r1)[:, None] * dd
        nrm = np.stack([p[:, 0] - cx, p[:, 1] - cy, np.zeros(len(dd))], -1) / radius
        take(np.where(ok, r1, np.nan), kind, nrm, None, idx)

    @staticmethod
    def _labels(surface):
        lut = np.full(256, LABELS["sky"], dtype=np.uint8)
        for kind in Surface:
            if kind != Surface.SKY:
                lut[kind] = kind
        return lut[surface]

    def _window_plane(self, cam: CameraState):
        """Least-squares plane of the true road under the window, in camera coordinates."""
        X, Z = np.meshgrid(np.linspace(-3, 3, 13), np.linspace(4, 30, 27))
        # Points of the ground below the window positions of a level road in the camera's frame.
        pts_cam = np.stack([X.ravel(), np.full(X.size, cam.camera_height), Z.ravel()], -1)
        world = pts_cam @ cam.R_wc.T + cam.p_wc
        world[:, 2] = self.ground_z(world[:, 0], world[:, 1])
        fit = fit_plane_lstsq((world - cam.p_wc) @ cam.R_wc)
        return fit.normal, fit.offset


def lidar_sample(
    depth: np.ndarray, K: np.ndarray, beams: int = 64, elevation=(2.0, -24.8), azimuth_step_deg: float = 0.18
) -> np.ndarray:
    """Sparse depth where a spinning 64-beam scanner at the camera centre would measure.

    Beams at evenly spaced elevations (KITTI's HDL-64E: about +2 to -24.8 deg), one
    return every ``azimuth_step_deg``; each return lands on the pixel its ray
    crosses, and takes the rendered depth there (the scanner sees what the camera sees).
    """
    h, w = depth.shape
    elev = np.radians(np.linspace(elevation[0], elevation[1], beams))
    half_fov = math.atan2(max(K[0, 2], w - K[0, 2]), K[0, 0])
    az = np.radians(np.arange(-math.degrees(half_fov), math.degrees(half_fov), azimuth_step_deg))
    E, A = np.meshgrid(elev, az, indexing="ij")
    x = np.sin(A) * np.cos(E)
    y = -np.sin(E)
    z = np.cos(A) * np.cos(E)
    u = np.round(K[0, 0] * x / z + K[0, 2]).astype(int)
    v = np.round(K[1, 1] * y / z + K[1, 2]).astype(int)
    keep = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.zeros_like(depth)
    out[v[keep], u[keep]] = depth[v[keep], u[keep]]
    return out
