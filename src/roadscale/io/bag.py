"""ROS bags as a source of frames: ROS 1 ``.bag``, ROS 2 bags (a folder with ``metadata.yaml``,
SQLite or MCAP storage) and bare ``.mcap`` / ``.db3`` files, read with ``rosbags`` (pure Python,
no ROS installed; the ``ros`` extra).

A bag holds images on a topic (``sensor_msgs/Image`` raw, or ``sensor_msgs/CompressedImage`` JPEG
or PNG) and, usually beside it, the camera on a ``sensor_msgs/CameraInfo`` topic. ``probe_bag``
picks the topics (the only image topic unless one is named; the camera_info of the image topic's
namespace), the image size and the first CameraInfo; ``iter_bag_frames`` decodes the images one
message at a time (bounded memory), every Nth between two times, with the messages' header stamps.
"""

from __future__ import annotations

import functools
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError
from PIL import Image as PILImage

from ..errors import InputError, require_packages

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.
# rosbags (optional extras) imported where used: a plain install runs without it.

__all__ = [
    "BAG_SUFFIXES",
    "BagInfo",
    "is_bag",
    "probe_bag",
    "iter_bag_frames",
    "decode_image",
    "write_image_bag",
    "write_depth_mcap",
    "DEPTH_TOPIC",
    "DEPTH_INFO_TOPIC",
    "CALIBRATION_TOPIC",
    "POINTS_TOPIC",
    "SPEED_TYPES",
    "SpeedMessages",
    "read_speed_topic",
]

BAG_SUFFIXES = (".bag", ".mcap", ".db3")
_IMAGE = "sensor_msgs/msg/Image"
_COMPRESSED = "sensor_msgs/msg/CompressedImage"
_CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
#: Raw encodings read (sensor_msgs/image_encodings.h names): colour, grey, and Bayer (OpenCV's
#: demosaicing; ROS's RGGB is OpenCV's BayerBG: OpenCV names the pattern from the second row).
_BAYER = {
    "bayer_rggb8": "BayerBG2RGB",
    "bayer_bggr8": "BayerRG2RGB",
    "bayer_gbrg8": "BayerGR2RGB",
    "bayer_grbg8": "BayerGB2RGB",
}
ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "8UC3", "8UC1", *_BAYER)


def is_bag(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a bag: a ``.bag``/``.mcap``/``.db3`` file or a ROS 2 bag folder."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix.lower() in BAG_SUFFIXES


@dataclass(frozen=True)
class BagInfo:
    """What ``probe_bag`` found.

    Attributes:
        topic: the image topic read.
        count: its messages (frames before ``--every``).
        size: (H, W) of its first image.
        info_topic: the CameraInfo topic used, or None.
        camera_info: the first CameraInfo's fields (width, height, k, d, distortion_model) as a
            camera-file mapping (``camera.files.camera_from_mapping``), or None.
        first_stamp: the first image's header stamp, seconds.
        rate: images a second over the bag's recording (None for a single image).
    """

    topic: str
    count: int
    size: tuple[int, int]
    info_topic: str | None = None
    camera_info: dict | None = field(default=None, compare=False)
    first_stamp: float = 0.0
    rate: float | None = None


def _reader(path: Path):
    require_packages(f"reading the bag {path}", ("rosbags",), "ros")
    from rosbags.highlevel import AnyReader

    return AnyReader([path])


def _open_errors():
    """The exceptions a damaged or foreign bag raises in rosbags (one line each: InputError)."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error

    return (
        AnyReaderError,
        Reader1Error,
        Reader2Error,
        KeyError,
        ValueError,
        EOFError,
        OSError,
        AssertionError,
    )


def _bag_error(path: Path, exc: BaseException) -> InputError:
    text = " ".join(str(exc).split())[:160] or type(exc).__name__
    return InputError(
        f"{path}: not a readable bag ({text}); a recording cut off before it was closed "
        "needs `ros2 bag reindex` or `rosbag reindex` first"
    )


def _stamp(msg, fallback_ns: int) -> float:
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is None or (stamp.sec == 0 and stamp.nanosec == 0):
        return fallback_ns * 1e-9  # no header stamp: the time the message was recorded
    return stamp.sec + stamp.nanosec * 1e-9


def probe_bag(path: str | os.PathLike, topic: str | None = None, info_topic: str | None = None) -> BagInfo:
    """The image topic, its size and count, and the camera of a bag (see the module docstring).

    A run asks several times (the size, the camera, the frame count, the topic to read, the video's
    rate): the answer is kept for the bag's files as they are (their sizes and modification times).

    Raises:
        InputError: no image topic, several and no ``topic``, an unknown ``topic`` or
            ``info_topic``, an unreadable or empty bag, an image encoding not read here.
    """
    path = Path(path)
    return _probe_cached(path, _files_state(path), topic, info_topic)


def _files_state(path: Path) -> tuple:
    """(name, size, mtime) of a bag's file, or of each file of a ROS 2 bag folder."""
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    return tuple((str(p), p.stat().st_size, p.stat().st_mtime_ns) for p in files if p.exists())


@functools.lru_cache(maxsize=16)
def _probe_cached(path: Path, state: tuple, topic: str | None, info_topic: str | None) -> BagInfo:
    try:
        with _reader(path) as reader:
            images = [c for c in reader.connections if c.msgtype in (_IMAGE, _COMPRESSED)]
            infos = [c for c in reader.connections if c.msgtype == _CAMERA_INFO]
            chosen = _image_topic(path, reader.connections, images, topic)
            image_conns = [c for c in images if c.topic == chosen]
            info_name = _info_topic(path, chosen, infos, info_topic)
            count = sum(c.msgcount for c in image_conns)
            first = next(reader.messages(connections=image_conns), None)
            if first is None or count == 0:
                raise InputError(f"{path}: the image topic {chosen} has no messages")
            connection, time_ns, raw = first
            message = reader.deserialize(raw, connection.msgtype)
            rgb = decode_image(message, connection.msgtype, f"{path}: {chosen}")
            duration = reader.duration * 1e-9
            rate = (count - 1) / duration if count > 1 and duration > 0 else None
            camera_info = None
            if info_name is not None:
                info_conns = [c for c in infos if c.topic == info_name]
                info = next(reader.messages(connections=info_conns), None)
                if info is not None:
                    camera_info = _camera_info_fields(reader.deserialize(info[2], info[0].msgtype))
    except InputError:
        raise
    except _open_errors() as exc:
        raise _bag_error(path, exc) from None
    return BagInfo(chosen, count, rgb.shape[:2], info_name, camera_info, _stamp(message, time_ns), rate)


def _named(path: Path, what: str, topic: str, names: list[str]) -> str:
    """``topic`` if the bag has it among its ``what`` topics ``names``, else the one-line refusal."""
    if topic not in names:
        raise InputError(f"{path}: no {what} topic {topic}; its {what} topics: {', '.join(names) or 'none'}")
    return topic


def _image_topic(path: Path, connections, images, topic: str | None) -> str:
    names = sorted({c.topic for c in images})
    if topic is not None:
        return _named(path, "image", topic, names)
    if not names:
        others = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in connections)[:8]) or "none"
        raise InputError(
            f"{path}: no image topic (sensor_msgs Image or CompressedImage); its topics: {others}"
        )
    if len(names) > 1:
        raise InputError(f"{path}: {len(names)} image topics ({', '.join(names)}); choose one with --topic")
    return names[0]


def _info_topic(path: Path, image_topic: str, infos, info_topic: str | None) -> str | None:
    names = sorted({c.topic for c in infos})
    if info_topic is not None:
        return _named(path, "CameraInfo", info_topic, names)
    namespace = image_topic.rsplit("/", 1)[0]
    beside = f"{namespace}/camera_info"
    if beside in names:
        return beside
    return names[0] if len(names) == 1 else None


def _camera_info_fields(msg) -> dict:
    """A CameraInfo message as a camera-file mapping (ROS 1 names K, D; ROS 2 k, d)."""
    k = getattr(msg, "k", None)
    k = getattr(msg, "K", None) if k is None else k
    d = getattr(msg, "d", None)
    d = getattr(msg, "D", None) if d is None else d
    return {
        "width": int(msg.width), "height": int(msg.height), "k": [float(v) for v in np.asarray(k).ravel()],
        "d": [float(v) for v in np.asarray(d if d is not None else []).ravel()],
        "distortion_model": str(msg.distortion_model or "plumb_bob"),
    }  # fmt: skip


def decode_image(msg, msgtype: str, where: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a ``sensor_msgs/Image`` or ``CompressedImage`` message."""
    if msgtype == _COMPRESSED:
        try:
            with Image.open(io.BytesIO(bytes(msg.data))) as image:
                return np.asarray(image.convert("RGB"))
        except (UnidentifiedImageError, OSError) as exc:
            raise InputError(f"{where}: a CompressedImage that is not a JPEG or PNG ({exc})") from None
    encoding = str(msg.encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    depth_bytes = {"mono16": 2, "rgba8": 4, "bgra8": 4, "rgb8": 3, "bgr8": 3, "8UC3": 3}.get(encoding, 1)
    if encoding not in ENCODINGS:
        raise InputError(
            f"{where}: image encoding {encoding!r} is not read here; one of {', '.join(ENCODINGS)}"
        )
    if height <= 0 or width <= 0 or step < width * depth_bytes or data.size < step * height:
        raise InputError(
            f"{where}: an Image of {width}x{height} with step {step} holds {data.size} bytes; it is cut short"
        )
    rows = data[: step * height].reshape(height, step)[:, : width * depth_bytes]
    if encoding == "mono16":
        values = rows.view(">u2" if msg.is_bigendian else "<u2").reshape(height, width)
        grey = (values >> 8).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if encoding in ("mono8", "8UC1"):
        return np.repeat(rows.reshape(height, width, 1), 3, axis=2)
    if encoding in _BAYER:
        import cv2

        return cv2.cvtColor(np.ascontiguousarray(rows), getattr(cv2, f"COLOR_{_BAYER[encoding]}"))
    pixels = rows.reshape(height, width, depth_bytes)[:, :, :3]
    # 8UC3 is what cv_bridge writes for an OpenCV image: BGR.
    bgr = encoding.startswith("bgr") or encoding == "8UC3"
    return np.ascontiguousarray(pixels[:, :, ::-1] if bgr else pixels)


def iter_bag_frames(
    path: str | os.PathLike, topic: str, every: int = 1, start: float = 0.0, end: float | None = None
) -> Iterator[tuple[int, float, np.ndarray]]:
    """(message index, header stamp in seconds, (H, W, 3) uint8 RGB) of the images of ``topic``,
    decoded one message at a time: as ``io.video.iter_video_frames`` selects a video's frames,
    every ``every``-th from the first at or after ``start`` seconds after the topic's first image,
    until ``end``.

    Raises:
        InputError: an unreadable bag, a message that is no image read here, an image whose size
            differs from the first one's, no image between ``start`` and ``end``.
    """
    path = Path(path)
    first, size, kept, position = None, None, 0, 0
    try:
        with _reader(path) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            for index, (connection, time_ns, raw) in enumerate(reader.messages(connections=conns)):
                msg = reader.deserialize(raw, connection.msgtype)
                stamp = _stamp(msg, time_ns)
                first = stamp if first is None else first
                if stamp - first < start - 1e-9:
                    continue
                if end is not None and stamp - first >= end - 1e-9:
                    break
                if position % every == 0:
                    rgb = decode_image(msg, connection.msgtype, f"{path}: {topic} message {index}")
                    if size is not None and rgb.shape[:2] != size:
                        raise InputError(
                            f"{path}: {topic} message {index} is {rgb.shape[1]}x{rgb.shape[0]} but the "
                            f"topic started {size[1]}x{size[0]}; the image size must not change"
                        )
                    size = rgb.shape[:2]
                    kept += 1
                    yield index, stamp, rgb
                position += 1
    except InputError:
        raise
    except _open_errors() as exc:
        raise _bag_error(path, exc) from None
    if kept == 0:
        raise InputError(f"{path}: no image on {topic} between --start {start:g} s and --end {end} s")


def write_image_bag(
    path: str | os.PathLike,
    frames,
    K: np.ndarray,
    *,
    kind: str = "ros2",
    encoding: str = "rgb8",
    topics: tuple[str, ...] = ("/cam/image_raw",),
    info_topic: str | None = "/cam/camera_info",
    distortion: tuple[float, ...] = (0.0,) * 5,
    start: float = 100.0,
    rate: float = 10.0,
    speeds=None,
    speed_topic: str = "/odom",
) -> Path:
    """Write (H, W, 3) uint8 RGB ``frames`` as a bag, the way a camera driver records them: a ROS 2 bag
    folder (``kind`` "ros2": SQLite, "mcap": MCAP) or a ROS 1 ``.bag``; each frame on every one of
    ``topics`` as a ``sensor_msgs/Image`` (``encoding`` rgb8 or bgr8) or ``CompressedImage`` ("png",
    "jpeg"), stamped ``start + k / rate`` seconds, beside a ``CameraInfo`` of ``K`` (3, 3) and
    ``distortion`` (plumb_bob) on ``info_topic`` (None: none), and with ``speeds`` (m/s, one a
    frame) a ``nav_msgs/Odometry`` on ``speed_topic`` moving forward at that speed. For tests,
    benchmarks and converting image folders; returns ``path``."""
    require_packages("writing a bag", ("rosbags",), "ros")
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    path, ros1 = Path(path), kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    compressed = encoding in ("png", "jpeg")
    Image = store.types[_COMPRESSED if compressed else _IMAGE]
    Info = store.types[_CAMERA_INFO]
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    writer: Writer1 | Writer2 = Writer1(path) if ros1 else Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        info_conn = (
            writer.add_connection(info_topic, Info.__msgtype__, typestore=store) if info_topic else None
        )
        image_conns = [writer.add_connection(topic, Image.__msgtype__, typestore=store) for topic in topics]
        Odometry = store.types["nav_msgs/msg/Odometry"]
        odom_conn = (
            None
            if speeds is None
            else writer.add_connection(speed_topic, Odometry.__msgtype__, typestore=store)
        )
        for k, rgb in enumerate(frames):
            time_ns = round((start + k / rate) * 1e9)
            header = _header(store, ros1, k, time_ns)
            image = _image_message(Image, header, np.asarray(rgb), encoding)
            if info_conn is not None:
                info = _info_message(store, ros1, header, rgb.shape[:2], K, distortion)
                writer.write(info_conn, time_ns, serialize(info, Info.__msgtype__))
            for conn in image_conns:
                writer.write(conn, time_ns, serialize(image, Image.__msgtype__))
            if odom_conn is not None:
                odometry = _odometry_message(store, header, float(speeds[k]))
                writer.write(odom_conn, time_ns, serialize(odometry, Odometry.__msgtype__))
    return path


def _odometry_message(store, header, speed: float):
    types = store.types
    vector = types["geometry_msgs/msg/Vector3"]
    origin = types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0)
    level = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = types["geometry_msgs/msg/Pose"](position=origin, orientation=level)
    twist = types["geometry_msgs/msg/Twist"](
        linear=vector(x=speed, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=0.0)
    )
    covariance = np.zeros(36)
    return types["nav_msgs/msg/Odometry"](
        header=header,
        child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=covariance),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=covariance),
    )


def _header(store, ros1: bool, k: int, time_ns: int):
    stamp = store.types["builtin_interfaces/msg/Time"](sec=time_ns // 10**9, nanosec=time_ns % 10**9)
    Header = store.types["std_msgs/msg/Header"]
    return Header(seq=k, stamp=stamp, frame_id="camera") if ros1 else Header(stamp=stamp, frame_id="camera")


def _image_message(Image, header, rgb: np.ndarray, encoding: str):
    if encoding in ("png", "jpeg"):
        buffer = io.BytesIO()
        PILImage.fromarray(rgb).save(buffer, encoding.upper())
        return Image(header=header, format=encoding, data=np.frombuffer(buffer.getvalue(), np.uint8))
    pixels = rgb[:, :, ::-1] if encoding == "bgr8" else rgb
    return Image(
        header=header,
        height=rgb.shape[0],
        width=rgb.shape[1],
        encoding=encoding,
        is_bigendian=0,
        step=rgb.shape[1] * 3,
        data=np.ascontiguousarray(pixels).ravel(),
    )


def _info_message(store, ros1: bool, header, size: tuple[int, int], K: np.ndarray, distortion):
    matrices = {
        "d": np.asarray(distortion, dtype=np.float64),
        "k": np.asarray(K, dtype=np.float64).ravel(),
        "r": np.eye(3).ravel(),
        "p": np.zeros(12),
    }
    if ros1:  # ROS 1's CameraInfo names them D, K, R, P
        matrices = {key.upper(): value for key, value in matrices.items()}
    roi = store.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    Info = store.types[_CAMERA_INFO]
    return Info(
        header=header,
        height=size[0],
        width=size[1],
        distortion_model="plumb_bob",
        binning_x=0,
        binning_y=0,
        roi=roi,
        **matrices,
    )


#: Message types a speed is read from: the path to the linear velocity (m/s) in each, or None
#: for a position (NavSatFix: degrees, the speed from successive fixes).
SPEED_TYPES = {
    "nav_msgs/msg/Odometry": ("twist", "twist", "linear"),
    "geometry_msgs/msg/TwistStamped": ("twist", "linear"),
    "geometry_msgs/msg/TwistWithCovarianceStamped": ("twist", "twist", "linear"),
    "sensor_msgs/msg/NavSatFix": None,
}


@dataclass(frozen=True)
class SpeedMessages:
    """The messages of a bag's speed topic: header stamps (N,) seconds, and either speeds (N,) m/s
    (the linear velocity's norm: an odometry's twist is in the robot's frame, its norm is the
    speed in any) or positions (N, 2) latitude and longitude in degrees (NavSatFix); ``skipped``
    counts fixes without a position (status NO_FIX)."""

    topic: str
    msgtype: str
    times: np.ndarray
    speeds: np.ndarray | None
    positions: np.ndarray | None
    skipped: int = 0


def _speed_topic(path: Path, connections, topic: str | None) -> str:
    names = sorted({c.topic for c in connections if c.msgtype in SPEED_TYPES})
    if topic is not None:
        return _named(path, "speed (Odometry, TwistStamped or NavSatFix)", topic, names)
    if not names:
        raise InputError(
            f"{path}: no speed topic (nav_msgs/Odometry, geometry_msgs/TwistStamped, "
            "TwistWithCovarianceStamped or sensor_msgs/NavSatFix); give --speed a CSV, GPX or NMEA log"
        )
    if len(names) > 1:
        raise InputError(
            f"{path}: {len(names)} speed topics ({', '.join(names)}); choose one with --speed-topic"
        )
    return names[0]


def read_speed_topic(path: str | os.PathLike, topic: str | None = None) -> SpeedMessages:
    """The speed messages of a bag (``topic``, or its only speed topic; ``SPEED_TYPES``), one
    message at a time.

    Raises:
        InputError: no speed topic, several and no ``topic``, an unreadable bag.
    """
    path = Path(path)
    times: list[float] = []
    values: list = []
    skipped = 0
    try:
        with _reader(path) as reader:
            chosen = _speed_topic(path, reader.connections, topic)
            conns = [c for c in reader.connections if c.topic == chosen]
            msgtype = conns[0].msgtype
            route = SPEED_TYPES[msgtype]
            for connection, time_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, connection.msgtype)
                if route is None:
                    if int(msg.status.status) < 0:  # NavSatStatus.STATUS_NO_FIX
                        skipped += 1
                        continue
                    values.append((float(msg.latitude), float(msg.longitude)))
                else:
                    vector = functools.reduce(getattr, route, msg)
                    values.append(float(np.linalg.norm([vector.x, vector.y, vector.z])))
                times.append(_stamp(msg, time_ns))
    except InputError:
        raise
    except _open_errors() as exc:
        raise _bag_error(path, exc) from None
    array = np.asarray(values, dtype=np.float64)
    positions = array.reshape(-1, 2) if route is None else None
    return SpeedMessages(
        chosen, msgtype, np.asarray(times), None if route is None else array, positions, skipped
    )


#: The topics ``write_depth_mcap`` writes.
DEPTH_TOPIC = "/roadscale/depth"
DEPTH_INFO_TOPIC = "/roadscale/camera_info"
CALIBRATION_TOPIC = "/roadscale/calibration"
POINTS_TOPIC = "/roadscale/points"


def _cloud_message(store, header, points: np.ndarray, colours: np.ndarray):
    """A ``sensor_msgs/PointCloud2`` of (N, 3) metres and (N, 3) uint8 colours: x, y, z float32 and
    rgb as one float32 holding 0x00RRGGBB (the packing RViz and Foxglove read), 16 bytes a point."""
    Field = store.types["sensor_msgs/msg/PointField"]
    record = np.empty(len(points), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    for i, name in enumerate("xyz"):
        record[name] = points[:, i]
    c = colours.astype(np.uint32)
    record["rgb"] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    fields = [
        Field(name=n, offset=4 * i, datatype=Field.FLOAT32, count=1)
        for i, n in enumerate(("x", "y", "z", "rgb"))
    ]
    return store.types["sensor_msgs/msg/PointCloud2"](
        header=header,
        height=1,
        width=len(points),
        fields=fields,
        is_bigendian=False,
        point_step=16,
        row_step=16 * len(points),
        data=record.view(np.uint8).ravel(),
        is_dense=True,
    )


def write_depth_mcap(path: str | os.PathLike, frames) -> int:
    """Write metric depth as a ROS 2 MCAP file that plays beside the original drive (Foxglove, rosbags,
    ``ros2 bag play``), atomically; returns the frames written.

    ``frames`` yields (stamp in seconds, (H, W) float32 metres with NaN where there is none, or None
    for a frame with no scale, (3, 3) K of that grid, the frame's calibration as a JSON-able dict,
    a point cloud ((N, 3) float32 metres, (N, 3) uint8 colours) or None).
    Each frame is a ``sensor_msgs/Image`` 32FC1 on ``DEPTH_TOPIC`` and its ``CameraInfo`` on
    ``DEPTH_INFO_TOPIC`` (none for a frame with no scale), a ``std_msgs/String`` holding the
    calibration's JSON on ``CALIBRATION_TOPIC``, and its cloud as a ``sensor_msgs/PointCloud2`` on
    ``POINTS_TOPIC`` (``_cloud_message``), all with the frame's stamp.
    """
    require_packages("--mcap-out", ("rosbags",), "ros")
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    store = get_typestore(Stores.ROS2_HUMBLE)
    Image, Info = store.types[_IMAGE], store.types[_CAMERA_INFO]
    String = store.types["std_msgs/msg/String"]
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    count = 0
    try:
        bag = folder / "bag"
        with Writer2(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            depth_conn = writer.add_connection(DEPTH_TOPIC, Image.__msgtype__, typestore=store)
            info_conn = writer.add_connection(DEPTH_INFO_TOPIC, Info.__msgtype__, typestore=store)
            text_conn = writer.add_connection(CALIBRATION_TOPIC, String.__msgtype__, typestore=store)
            Cloud = store.types["sensor_msgs/msg/PointCloud2"]
            cloud_conn = writer.add_connection(POINTS_TOPIC, Cloud.__msgtype__, typestore=store)
            for k, (stamp, depth, K, calibration, cloud) in enumerate(frames):
                time_ns = round(stamp * 1e9)
                header = _header(store, False, k, time_ns)
                if depth is not None:
                    metres = np.ascontiguousarray(depth, dtype="<f4")
                    height, width = metres.shape
                    image = Image(
                        header=header,
                        height=height,
                        width=width,
                        encoding="32FC1",
                        is_bigendian=0,
                        step=width * 4,
                        data=metres.view(np.uint8).ravel(),
                    )
                    writer.write(depth_conn, time_ns, store.serialize_cdr(image, Image.__msgtype__))
                    info = _info_message(store, False, header, (height, width), K, (0.0,) * 5)
                    writer.write(info_conn, time_ns, store.serialize_cdr(info, Info.__msgtype__))
                text = String(data=json.dumps(calibration, sort_keys=True, default=float))
                writer.write(text_conn, time_ns, store.serialize_cdr(text, String.__msgtype__))
                if cloud is not None:
                    message = _cloud_message(store, header, *cloud)
                    writer.write(cloud_conn, time_ns, store.serialize_cdr(message, Cloud.__msgtype__))
                count += 1
        os.replace(next(bag.glob("*.mcap")), path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)  # ours: made above
    return count
