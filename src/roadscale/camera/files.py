"""Camera files: roadscale's own YAML, OpenCV calibration files, ROS camera_info, KITTI calibration.

roadscale's camera file (``--camera cam.yaml``; README, "Your own camera")::

    width: 1600            # pixels of the images the intrinsics are for
    height: 900
    fx: 1266.4             # pixels
    fy: 1266.4
    cx: 816.3
    cy: 491.5
    camera_height: 1.50    # metres above the road (optional; default 1.65 or --camera-height)
    pitch_deg: 0.0         # mounting pitch, > 0 looks down (optional)
    roll_deg: 0.0          # > 0: right side lower (optional)
    distortion: [-0.05, 0.01, 0.0, 0.0, 0.0]   # OpenCV k1, k2, p1, p2[, k3...] (optional)
    fisheye: false         # true: distortion is OpenCV's fisheye model k1..k4 (optional)
    bonnet_row: 790        # first row showing the car's own bonnet or dashboard (optional)

``read_camera_file`` also reads, by content: OpenCV ``cv::FileStorage`` YAML/XML
(``camera_matrix``, ``distortion_coefficients``, ``image_width``, ``image_height``:
what ``calibrateCamera`` samples write; ``distortion_model: fisheye`` or ``equidistant``
for ``cv::fisheye``), ROS ``camera_info`` YAML (the ``camera_calibration_parsers`` layout,
and the message layout with ``K``/``D`` or ``k``/``d``; ``plumb_bob``,
``rational_polynomial`` or ``equidistant``), K as a 3x3 list (nuScenes' ``camera_intrinsic``;
``width``/``height``, or the images' size; a calibrated_sensor record's ``translation`` and
``rotation`` give the camera's height and mounting), and KITTI ``calib_cam_to_cam.txt`` /
``calib/XXXXXX.txt``. A key given twice is refused (YAML would keep the last silently).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.orientation import pitch_roll_from_normal
from ..io import write_text
from ..kitti.camera import read_camera_intrinsics
from ..nominal import NOMINAL_CAMERA_HEIGHT
from .model import Camera

# OpenCV, PyYAML imported where used: the command line starts, and the numpy core runs, without loading
# them.

__all__ = ["read_camera_file", "write_camera_file", "CAMERA_FILE_EXTS", "DRIVE_CAMERA_FILE"]

CAMERA_FILE_EXTS = (".yaml", ".yml", ".xml", ".json", ".txt")
#: The camera file a KITTI-layout drive folder may hold (``roadscale synth`` writes one for each
#: drive; ``roadscale train --framing crop`` frames the drive by it).
DRIVE_CAMERA_FILE = "camera.yaml"
_OPTIONAL = ("camera_height", "pitch_deg", "roll_deg")
#: Optional in every format (no default: an image shows no bonnet unless told).
_BONNET = "bonnet_row"
_STANDARD_MODELS = ("plumb_bob", "rational_polynomial", "opencv", "radtan", "pinhole")
_FISHEYE_MODELS = ("equidistant", "fisheye", "kannala_brandt")
_K_KEYS = ("K", "k", "camera_intrinsic", "intrinsic_matrix")
_MAX_BYTES = 1 << 20


#: Brackets deeper than this are no camera file's (a 3x3 list of lists inside a record is 3 deep);
#: YAML parsers take seconds to reach their recursion limit on a small file nested thousands deep.
_MAX_NESTING = 32


def _bracket_depth(text: str) -> int:
    """The deepest nesting of [ ] and { } in ``text`` (quotes ignored: a camera file has none)."""
    depth = deepest = 0
    for char in text:
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def read_camera_file(
    path: str | os.PathLike,
    *,
    cam: int = 2,
    image_size: tuple[int, int] | None = None,
    defaults: dict | None = None,
    nominal: list[str] | None = None,
) -> Camera:
    """The ``Camera`` a file describes (format found from its content).

    Args:
        path: the camera file.
        cam: KITTI camera index (KITTI files only).
        image_size: (H, W) of the images, for files that do not store it (KITTI object calibration).
        defaults: camera_height / pitch_deg / roll_deg for files that do not store them.
        nominal: if a list, the names of the fields neither the file nor ``defaults`` gave are
            appended to it (they got the nominal value: ``NOMINAL_CAMERA_HEIGHT``, a level mount),
            so a run can say so.

    Raises:
        InputError: unreadable, an unknown layout, missing fields (named), numbers that
            cannot be a camera (``Camera``'s checks), each message naming the file.
    """
    path = Path(path)
    text = _camera_text(path)
    defaults = {k: v for k, v in (defaults or {}).items() if v is not None}
    head = text.lstrip()[:200]
    try:
        if head.startswith("%YAML") or head.startswith("<?xml") or path.suffix.lower() == ".xml":
            fields = _read_opencv(path)
        elif _looks_like_kitti(text):
            if nominal is not None:
                nominal += [k for k in _OPTIONAL if k not in defaults]
            return _read_kitti(path, cam, image_size, defaults)
        else:
            fields = _read_yaml(path, text, image_size)
    except InputError as exc:
        message = str(exc)
        raise InputError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    except RecursionError:  # the parsers recurse once a level: a file nested thousands deep
        raise InputError(f"{path}: nested too deeply to be a camera file (a few flat fields are)") from None
    return _camera_of_fields(path, fields, defaults, nominal, str(path))


def _camera_of_fields(
    path: Path, fields: dict, defaults: dict, nominal: list[str] | None, name: str
) -> Camera:
    """The ``Camera`` of a file's (or message's) fields: the optional ones it lacks from ``defaults``,
    else the nominal values (their names appended to ``nominal``), the principal point checked."""
    if nominal is not None:
        nominal += [k for k in _OPTIONAL if k not in fields and k not in defaults]
    for key in _OPTIONAL:
        fields.setdefault(key, defaults.get(key, NOMINAL_CAMERA_HEIGHT if key == "camera_height" else 0.0))
    _check_principal_point(path, fields)
    return Camera(**fields, name=name)


def camera_from_mapping(
    data: dict, source: str, defaults: dict | None = None, nominal: list[str] | None = None
) -> Camera:
    """The ``Camera`` of a camera-info mapping that came from somewhere other than a file (a bag's
    ``sensor_msgs/CameraInfo``: width, height, k, d, distortion_model), read as a ROS camera file
    is; ``source`` names it in messages, ``defaults`` and ``nominal`` as for ``read_camera_file``."""
    defaults = defaults or {}
    where = Path(source)
    try:
        fields = _from_ros(where, data)
    except InputError as exc:
        message = str(exc)
        raise InputError(message if message.startswith(source) else f"{source}: {message}") from None
    return _camera_of_fields(where, fields, defaults, nominal, source)


def _camera_text(path: Path) -> str:
    """A camera file's text, bounded before any parser sees it (size, encoding, nesting)."""
    if not path.is_file():
        raise InputError(f"{path}: no such camera file")
    if path.stat().st_size > _MAX_BYTES:
        raise InputError(f"{path}: over 1 MiB; a camera file is a few lines")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file; give a camera file (YAML, XML or KITTI .txt)") from None
    if _bracket_depth(text) > _MAX_NESTING:
        raise InputError(f"{path}: nested too deeply to be a camera file (a few flat fields are)")
    return text


def write_camera_file(path: str | os.PathLike, camera: Camera, comment: str = "") -> None:
    """Write ``camera`` as roadscale's camera file (atomically), readable by ``read_camera_file``."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    for key, value in camera.as_dict().items():
        text = (
            "[" + ", ".join(repr(float(v)) for v in value) + "]" if isinstance(value, list) else repr(value)
        )
        lines.append(f"{key}: {text}")
    write_text(path, "\n".join(lines) + "\n")


# ---- formats ---------------------------------------------------------------------------------


def _looks_like_kitti(text: str) -> bool:
    keys = {line.split(":", 1)[0].strip() for line in text.splitlines() if ":" in line}
    return any(k.startswith("P_rect_0") or k in ("P0", "P1", "P2", "P3") for k in keys)


def _read_kitti(path: Path, cam: int, image_size, defaults) -> Camera:
    K, size = read_camera_intrinsics(path, cam)
    size = size or image_size
    if size is None:
        raise InputError(f"{path}: this KITTI calibration does not store the image size; give the images too")
    fields = {k: defaults.get(k, NOMINAL_CAMERA_HEIGHT if k == "camera_height" else 0.0) for k in _OPTIONAL}
    return Camera.from_K(K, size, **fields, name=str(path))


def _read_yaml(path: Path, text: str, image_size=None) -> dict:
    import yaml

    try:
        data = _load_yaml(text)
    except _DuplicateKey as exc:
        raise InputError(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" (line {where.line + 1})" if where is not None else ""
        raise InputError(f"{path}: not valid YAML{line}: {getattr(exc, 'problem', exc)}") from None
    except ValueError as exc:  # a constructor's own: an integer of over 4,300 digits, a bad date
        raise InputError(f"{path}: a value that is no camera's ({_first_line(exc)[:80]})") from None
    if isinstance(data, list) and any(isinstance(item, dict) and "camera_intrinsic" in item for item in data):
        raise InputError(
            f"{path}: a list of {len(data)} sensor records (nuScenes' calibrated_sensor.json); "
            "give the camera's own record (one {...} with its camera_intrinsic) as the camera file"
        )
    if not isinstance(data, dict):
        raise InputError(f"{path}: a camera file is a mapping of fields (width, height, fx, fy, cx, cy)")
    if any(key in data for key in ("camera_matrix", *_K_KEYS)):
        return _from_ros(path, data, image_size)
    return _roadscale_fields(path, data)


def _roadscale_fields(path: Path, data: dict) -> dict:
    """The fields of roadscale's own layout (module docstring), checked and named."""
    required = ("width", "height", "fx", "fy", "cx", "cy")
    missing = [k for k in required if k not in data]
    unknown = sorted(
        map(str, set(data) - set(required) - set(_OPTIONAL) - {"distortion", "fisheye", _BONNET})
    )
    if missing:
        typos = f"; unknown field(s) {', '.join(unknown)}: a typo?" if unknown else ""
        raise InputError(
            f"{path}: missing {', '.join(missing)}{typos} (a camera file needs width, height, fx, fy, cx, "
            "cy; "
            "README, 'Your own camera')"
        )
    if unknown:
        raise InputError(f"{path}: unknown field(s) {', '.join(map(str, unknown))}")
    fields = {k: _number(path, k, data[k]) for k in (*required, *(k for k in _OPTIONAL if k in data))}
    fields["distortion"] = _numbers(path, "distortion", data.get("distortion") or [])
    fisheye = data.get("fisheye", False)
    if not isinstance(fisheye, bool):
        raise InputError(f"{path}: fisheye must be true or false, got {fisheye!r}")
    fields["fisheye"] = fisheye
    if _BONNET in data:
        fields[_BONNET] = _number(path, _BONNET, data[_BONNET])
    return fields


def _from_ros(path: Path, data: dict, image_size=None) -> dict:
    """A camera matrix layout: ROS camera_info (camera_calibration_parsers' ``camera_matrix.data``,
    or the message's K/D, k/d), or K as a 3x3 list of lists (nuScenes' ``camera_intrinsic``);
    the image size as width/height or image_width/image_height; camera_height, pitch_deg and
    roll_deg kept when given. A bare K with no size (nuScenes' calibrated_sensor record) takes the
    images' size, (H, W) ``image_size``, as KITTI's object calibration does."""
    K, D = _matrix_and_distortion(path, data)
    size_keys = next(
        (keys for keys in (("image_width", "image_height"), ("width", "height")) if keys[0] in data),
        ("image_width", "image_height") if "camera_matrix" in data else ("width", "height"),
    )
    missing = [k for k in size_keys if k not in data]
    if missing and "camera_matrix" not in data and not any(k in data for k in size_keys):
        if image_size is None:
            raise InputError(f"{path}: this camera matrix does not store the image size; give the images too")
        data = {**data, size_keys[0]: int(image_size[1]), size_keys[1]: int(image_size[0])}
    elif missing:
        raise InputError(f"{path}: missing {', '.join(missing)} (the image size the camera matrix is for)")
    fisheye = _is_fisheye(path, data.get("distortion_model"), D)
    fields = _from_matrix(path, K, D, data[size_keys[0]], data[size_keys[1]]) | {"fisheye": fisheye}
    if "camera_intrinsic" in data and "translation" in data and "rotation" in data:
        fields |= _nuscenes_mount(path, data["translation"], data["rotation"])
    return fields | {k: _number(path, k, data[k]) for k in (*_OPTIONAL, _BONNET) if k in data}


def _matrix_and_distortion(path: Path, data: dict) -> tuple[list, list]:
    """K's 9 numbers and the distortion coefficients of a camera-matrix layout."""
    if "camera_matrix" in data:
        dist = data.get("distortion_coefficients")
        D = _matrix_data(path, "distortion_coefficients", dist) if dist is not None else []
        return _matrix_data(path, "camera_matrix", data["camera_matrix"]), D
    key_k = next(key for key in _K_KEYS if key in data)
    key_d = next((key for key in ("D", "d", "distortion") if key in data), None)
    D = _numbers(path, key_d, data[key_d] or []) if key_d else []
    return _numbers(path, key_k, _flat(data[key_k])), D


def _nuscenes_mount(path: Path, translation, rotation) -> dict:
    """camera_height, pitch_deg and roll_deg of a nuScenes calibrated_sensor record.

    Its translation (metres) and rotation (quaternion w, x, y, z) take the camera's axes into the
    ego frame: x forward, y left, z up, with its origin under the rear axle on the ground
    (nuScenes devkit issues #161, #691), so the translation's z is the camera's height above the
    road the car stands on, and the ego frame's down axis seen from the camera is the road normal.
    """
    t = _numbers(path, "translation", translation)
    q = _numbers(path, "rotation", rotation)
    if len(t) != 3 or len(q) != 4:
        raise InputError(
            f"{path}: a calibrated_sensor record has translation [x, y, z] and rotation [w, x, y, z], "
            f"got {len(t)} and {len(q)} numbers"
        )
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > 1e-3:
        raise InputError(f"{path}: rotation must be a unit quaternion [w, x, y, z], its norm is {norm:.4g}")
    w, x, y, z = (v / norm for v in q)
    # The third row of the sensor-to-ego rotation: the ego up axis in camera coordinates.
    up = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    pitch, roll = pitch_roll_from_normal(-up)
    return {"camera_height": t[2], "pitch_deg": pitch, "roll_deg": roll}


def _flat(matrix):
    """A 3x3 list of lists as its 9 numbers, row-major (anything else as it is)."""
    if isinstance(matrix, list | tuple) and matrix and all(isinstance(row, list | tuple) for row in matrix):
        return [value for row in matrix for value in row]
    return matrix


def _read_opencv(path: Path) -> dict:
    import cv2

    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except (cv2.error, SystemError) as exc:
        problem = _first_line(exc)
        raise InputError(f"{path}: OpenCV cannot parse this FileStorage YAML/XML ({problem})") from None
    if not storage.isOpened():
        raise InputError(f"{path}: OpenCV cannot read this file as a FileStorage YAML/XML")
    try:
        return _read_storage(path, storage)
    except (cv2.error, SystemError) as exc:
        raise InputError(f"{path}: a field of an unexpected kind ({_first_line(exc)})") from None
    finally:
        storage.release()


def _first_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1][:160] if lines else type(exc).__name__


def _read_storage(path: Path, storage) -> dict:
    root = storage.root()
    names = set(root.keys())

    def first(*keys):
        for key in keys:
            if key in names and not storage.getNode(key).empty():
                return storage.getNode(key)
        return None

    K_node = first("camera_matrix", "cameraMatrix", "K", "intrinsics")
    if K_node is None:
        raise InputError(f"{path}: no camera_matrix (OpenCV calibration files name it camera_matrix)")
    K = _node_numbers(path, "camera_matrix", K_node)
    D_node = first("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")
    D = _node_numbers(path, "distortion_coefficients", D_node) if D_node is not None else None
    w_node, h_node = first("image_width", "width"), first("image_height", "height")
    if w_node is None or h_node is None:
        raise InputError(f"{path}: missing image_width / image_height (the size camera_matrix is for)")
    width, height = w_node.real(), h_node.real()
    model_node = first("distortion_model", "camera_model")
    model = model_node.string() if model_node is not None and model_node.isString() else None
    D_values = [] if D is None else D
    fields = _from_matrix(path, K, D_values, width, height)
    bonnet = first(_BONNET)
    if bonnet is not None:
        fields[_BONNET] = bonnet.real()
    return fields | {"fisheye": _is_fisheye(path, model, D_values)}


def _node_numbers(path: Path, key: str, node) -> list:
    """The numbers of an ``!!opencv-matrix`` (or a plain sequence) node, row-major."""
    if node.isSeq():
        return [node.at(i).real() for i in range(node.size())]
    matrix = node.mat() if node.isMap() else None
    if matrix is None:
        raise InputError(f"{path}: {key} is not a matrix (an !!opencv-matrix with rows, cols, dt and data)")
    return np.asarray(matrix, dtype=np.float64).ravel().tolist()


class _DuplicateKey(Exception):
    pass


def _load_yaml(text: str):
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def mapping(loader, node):
        seen = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node)
            if not isinstance(key, str | int | float | bool | None):
                break  # a list or mapping as a key: construct_mapping's own error says so
            if key in seen:
                raise _DuplicateKey(f"{key} is given twice (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return loader.construct_mapping(node)

    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    return yaml.load(text, Loader=Loader)  # noqa: S506 (a SafeLoader)


def _is_fisheye(path: Path, model, D: list) -> bool:
    if model is None:
        return False
    name = str(model).strip().lower()
    if name in _FISHEYE_MODELS:
        return True
    if name in _STANDARD_MODELS or not D:
        return False
    raise InputError(
        f"{path}: distortion_model {model!r} is not supported ({', '.join(_STANDARD_MODELS[:2])} or "
        f"{_FISHEYE_MODELS[0]}); undistort the images first and give a pinhole camera"
    )


# ---- checks ----------------------------------------------------------------------------------


def _from_matrix(path: Path, K: list, D: list, width, height) -> dict:
    if len(K) != 9:
        raise InputError(f"{path}: the camera matrix must have 9 numbers, got {len(K)}")
    K_array = np.asarray(K, dtype=np.float64).reshape(3, 3)
    if not K_array.any():  # what a ROS driver publishes for a camera nobody calibrated
        raise InputError(
            f"{path}: the camera matrix is all zeros (an uncalibrated camera); calibrate it (OpenCV's "
            "calibrateCamera or ROS camera_calibration) and give that file"
        )
    if not np.allclose(K_array[2], [0.0, 0.0, 1.0]) or abs(K_array[1, 0]) > 1e-9:
        raise InputError(f"{path}: the camera matrix's last row must be (0, 0, 1), got {K_array[2].tolist()}")
    if abs(K_array[0, 1]) > 1e-6 * max(abs(K_array[0, 0]), 1.0):
        raise InputError(f"{path}: the camera matrix has a skew term; roadscale's cameras have none")
    return {
        "fx": K_array[0, 0], "fy": K_array[1, 1], "cx": K_array[0, 2], "cy": K_array[1, 2],
        "width": _number(path, "image width", width), "height": _number(path, "image height", height),
        "distortion": tuple(D),
    }  # fmt: skip


def _matrix_data(path: Path, key: str, node) -> list:
    if not isinstance(node, dict) or "data" not in node:
        raise InputError(f"{path}: {key} must have a 'data' list")
    return _numbers(path, key, node["data"])


#: Larger numbers are no camera's (and a 400-digit integer overflows a float).
_MAX_MAGNITUDE = 1e12


def _number(path: Path, key: str, value):
    if isinstance(value, str):
        value = _yaml_float(value)  # YAML 1.1 reads 1e3 (no dot) as a string
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{path}: {key} must be a finite number, got {_shown(value)}")
    if (
        isinstance(value, int)
        and value.bit_length() > 60
        or not math.isfinite(value)
        or abs(value) > _MAX_MAGNITUDE
    ):
        raise InputError(
            f"{path}: {key} must be a finite number under {_MAX_MAGNITUDE:g}, got {_shown(value)}"
        )
    return value


def _shown(value) -> str:
    """A value for a message, cut to 40 characters (a file may hold anything)."""
    if isinstance(value, int) and value.bit_length() > 60:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _yaml_float(text: str):
    try:
        return float(text) if any(c.isdigit() for c in text) and "_" not in text else text
    except ValueError:
        return text


def _numbers(path: Path, key: str, values) -> list:
    if not isinstance(values, list | tuple):
        raise InputError(f"{path}: {key} must be a list of numbers, got {values!r}")
    return [_number(path, key, v) for v in values]


def _check_principal_point(path: Path, fields: dict) -> None:
    # Inside the image for a camera file: outside means width/height and cx/cy disagree.
    w, h, cx, cy = (fields[k] for k in ("width", "height", "cx", "cy"))
    if not (isinstance(w, int | float) and isinstance(h, int | float) and w > 0 and h > 0):
        return  # Camera says what is wrong with the size
    if not (0 <= cx <= w and 0 <= cy <= h):
        raise InputError(
            f"{path}: the principal point ({cx:g}, {cy:g}) is outside the {w:g}x{h:g} image: "
            "are width/height and cx/cy of the same image?"
        )
