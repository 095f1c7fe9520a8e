"""Cameras: the camera-file formats, the checks a user's numbers get, undistortion, framing."""

import json
import math
import re

import numpy as np
import pytest
from conftest import KITTI_OBJECT, KITTI_RAW, requires_shared

from roadscale.camera import Camera, Framing, Undistorter, read_camera_file, write_camera_file
from roadscale.errors import InputError

FIELDS = {"fx": 1266.0, "fy": 1266.0, "cx": 816.3, "cy": 491.5}


def _cam(**changes):
    return Camera(**{**FIELDS, "width": 1600, "height": 900, "camera_height": 1.5, **changes})


def test_roadscale_yaml_round_trip(tmp_path):
    camera = _cam(pitch_deg=2.0, roll_deg=-0.5, distortion=(-0.1, 0.02, 0.001, 0.0, 0.0))
    write_camera_file(tmp_path / "cam.yaml", camera, "a dashcam")
    back = read_camera_file(tmp_path / "cam.yaml")
    assert back == camera and back.distortion == camera.distortion
    assert (tmp_path / "cam.yaml").read_text().startswith("# a dashcam\n")


def test_opencv_filestorage_yaml_and_xml(tmp_path):
    import cv2

    K = np.array([[1266.0, 0, 816.3], [0, 1265.0, 491.5], [0, 0, 1]])
    D = np.array([[-0.1, 0.02, 0.001, 0.002, 0.0]])
    for suffix in (".yaml", ".xml"):
        path = tmp_path / f"calib{suffix}"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 1600)
        fs.write("image_height", 900)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", D)
        fs.release()
        camera = read_camera_file(path, defaults={"camera_height": 1.4})
        assert (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height) == (
            1266.0, 1265.0, 816.3, 491.5, 1600, 900)  # fmt: skip
        assert camera.distortion == tuple(D.ravel()) and camera.camera_height == 1.4


def test_ros_camera_info_both_layouts(tmp_path):
    parsers = tmp_path / "parsers.yaml"
    parsers.write_text(
        "image_width: 1936\nimage_height: 1216\ncamera_name: front\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [2170.0, 0.0, 967.5, 0.0, 2170.0, 607.5, 0.0, 0.0, 1.0]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.05, 0.01, 0.0, 0.0, 0.0]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
    )
    message = tmp_path / "message.yaml"
    message.write_text(
        "height: 1216\nwidth: 1936\ndistortion_model: plumb_bob\nD: [-0.05, 0.01, 0.0, 0.0, 0.0]\n"
        "K: [2170.0, 0.0, 967.5, 0.0, 2170.0, 607.5, 0.0, 0.0, 1.0]\n"
    )
    a, b = read_camera_file(parsers), read_camera_file(message)
    assert a == b and a.size == (1216, 1936) and a.fx == 2170.0 and a.distortion[0] == -0.05
    # An uncalibrated camera's driver publishes K as nine zeros: say so, not "last row".
    message.write_text("height: 1216\nwidth: 1936\nD: []\nK: [0, 0, 0, 0, 0, 0, 0, 0, 0]\n")
    with pytest.raises(InputError, match="all zeros .an uncalibrated camera.; calibrate it"):
        read_camera_file(message)


def test_a_nested_camera_matrix_and_the_height_beside_it(tmp_path):
    # nuScenes' calibrated_sensor keeps K as a 3x3 list (camera_intrinsic) and no image size.
    path = tmp_path / "nuscenes.json"
    K = [[1266.4, 0.0, 816.3], [0.0, 1266.4, 491.5], [0.0, 0.0, 1.0]]
    path.write_text(json.dumps({"camera_intrinsic": K}))
    with pytest.raises(InputError, match="does not store the image size; give the images too"):
        read_camera_file(path)
    from_images = read_camera_file(path, image_size=(900, 1600))  # predict passes the images' size
    assert (from_images.size, from_images.fx, from_images.cy) == ((900, 1600), 1266.4, 491.5)
    with pytest.raises(InputError, match="principal point"):  # K of a larger image than these
        read_camera_file(path, image_size=(300, 400))
    path.write_text(json.dumps({"camera_intrinsic": K, "width": 1600}))
    with pytest.raises(InputError, match="missing height"):
        read_camera_file(path, image_size=(900, 1600))
    path.write_text(json.dumps({"camera_intrinsic": K, "width": 1600, "height": 900, "camera_height": 1.51}))
    camera = read_camera_file(path)
    assert (camera.fx, camera.cx, camera.cy, camera.size, camera.camera_height) == (
        1266.4, 816.3, 491.5, (900, 1600), 1.51)  # fmt: skip
    # A height written into a ROS camera_info file is the camera's, not dropped for the default.
    ros = tmp_path / "ros.yaml"
    ros.write_text("image_width: 1600\nimage_height: 900\ncamera_matrix:\n  data: "
                   f"{sum(K, [])}\ncamera_height: 1.42\npitch_deg: 1.5\n")  # fmt: skip
    assert (read_camera_file(ros).camera_height, read_camera_file(ros).pitch_deg) == (1.42, 1.5)


def _quaternion_wxyz(R: np.ndarray) -> list[float]:
    # Shepperd's formula, the branch for rotations of trace > -1 (the mounts below).
    w = math.sqrt(1.0 + np.trace(R)) / 2.0
    return [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]


def _nuscenes_record(right, forward, height: float) -> dict:
    """A calibrated_sensor record of a camera whose right and forward axes point so in the ego
    frame (x forward, y left, z up, origin on the ground)."""
    right, forward = np.asarray(right, float), np.asarray(forward, float)
    R = np.stack([right, np.cross(forward, right), forward], axis=1)  # camera x, y (down), z
    K = [[1266.4, 0.0, 816.3], [0.0, 1266.4, 491.5], [0.0, 0.0, 1.0]]
    return {"token": "t", "sensor_token": "s", "translation": [1.70, 0.016, height],
            "rotation": _quaternion_wxyz(R), "camera_intrinsic": K}  # fmt: skip


def test_a_nuscenes_record_gives_the_cameras_height_and_mounting(tmp_path):
    # The ego frame's origin is on the ground under the rear axle: the translation's z is the
    # camera's height; a camera looking 2 deg down has its optical axis 2 deg below the ego x axis.
    path = tmp_path / "CAM_FRONT.json"
    p, r = math.radians(2.0), math.radians(1.0)
    cases = {
        "level": ((0, -1, 0), (1, 0, 0), 0.0, 0.0),
        "2 deg down": ((0, -1, 0), (math.cos(p), 0, -math.sin(p)), 2.0, 0.0),
        "right side 1 deg lower": ((0, -math.cos(r), -math.sin(r)), (1, 0, 0), 0.0, 1.0),
    }
    for name, (right, forward, pitch, roll) in cases.items():
        path.write_text(json.dumps(_nuscenes_record(right, forward, 1.511)))
        camera = read_camera_file(path, image_size=(900, 1600))
        assert camera.camera_height == 1.511, name
        assert abs(camera.pitch_deg - pitch) < 1e-9 and abs(camera.roll_deg - roll) < 1e-9, name
    # An explicit height beside it wins; the command line's overrides win over both (predict).
    path.write_text(json.dumps(_nuscenes_record((0, -1, 0), (1, 0, 0), 1.511) | {"camera_height": 1.49}))
    assert read_camera_file(path, image_size=(900, 1600)).camera_height == 1.49
    bad = _nuscenes_record((0, -1, 0), (1, 0, 0), 1.511)
    path.write_text(json.dumps(bad | {"rotation": [1.0, 1.0, 0.0, 0.0]}))
    with pytest.raises(InputError, match="unit quaternion"):
        read_camera_file(path, image_size=(900, 1600))
    path.write_text(json.dumps(bad | {"translation": [1.7, 0.0]}))
    with pytest.raises(InputError, match=r"translation \[x, y, z\]"):
        read_camera_file(path, image_size=(900, 1600))
    path.write_text(json.dumps(bad | {"translation": [1.7, 0.0, 151.0]}))  # centimetres
    with pytest.raises(InputError, match="camera_height"):
        read_camera_file(path, image_size=(900, 1600))
    # The whole calibrated_sensor.json (a list of every sensor's record) is not one camera.
    path.write_text(json.dumps([bad, bad | {"token": "u"}]))
    with pytest.raises(InputError, match="give the camera's own record"):
        read_camera_file(path, image_size=(900, 1600))


@requires_shared
def test_kitti_calibration_files():
    raw = read_camera_file(KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt")
    assert raw.size == (375, 1242) and abs(raw.fx - 721.5377) < 1e-9
    with pytest.raises(InputError, match="does not store the image size"):
        read_camera_file(KITTI_OBJECT / "calib" / "000001.txt")
    obj = read_camera_file(KITTI_OBJECT / "calib" / "000001.txt", image_size=(375, 1242))
    assert obj.size == (375, 1242)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("width: 1600\nheight: 900\nfx: 1266\ncx: 800\ncy: 450\n", "missing fy"),
        ("width: 1600\nheight: 900\nfx: 0.79\nfy: 1.4\ncx: 800\ncy: 450\n", "cannot be in pixels"),
        ("width: 1600\nheight: 900\nfx: 4.2\nfy: 4.2\ncx: 800\ncy: 450\n", "fx=4.2 cannot be in pixels"),
        ("width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 1800\ncy: 450\n", "principal point"),
        (
            "width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\ncamera_height: -1\n",
            "camera_height",
        ),
        (  # centimetres
            "width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\ncamera_height: 150\n",
            "camera_height=150 m: a road camera sits 0.05-10 m above the road; give it in metres",
        ),
        ("width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\nfocal: 3\n", "unknown field"),
        ("width: 1600\nheight: 900\nfx: .nan\nfy: 1266\ncx: 800\ncy: 450\n", "finite number"),
        (
            "width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\ndistortion: [0.1, 0.2, 0.3]\n",
            "distortion",
        ),
        ("width: [1600\n", "not valid YAML"),
        ("- 1\n- 2\n", "mapping of fields"),
        (
            "width: 1600\nheight: 900\nwidth: 1280\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\n",
            "width is given twice \\(line 3\\)",
        ),
        ("width: 1600\nheight: 900\nfx: 1e6\nfy: 1e6\ncx: 800\ncy: 450\n", "field of view under 1.2 deg"),
        ("width: -1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\n", "width must be >= 1"),
        (  # k1 and p1 swapped, say
            "width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\ndistortion: [0, 0, 2.5, 0, 0]\n",
            "folds the image over itself",
        ),
        (  # coefficients for a much smaller focal length
            "width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\ndistortion: [40, 0, 0, 0, 0]\n",
            "outside the lens's image",
        ),
        (
            "width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\ndistortion: [0.1, 0, 0, 0, 0]\n"
            "fisheye: true\n",
            "fisheye camera has 4 distortion coefficients",
        ),
        ("width: 1600\nheight: 900\nfx: 1266\nfy: 1266\ncx: 800\ncy: 450\nfisheye: 1\n", "true or false"),
        (
            "image_width: 1600\nimage_height: 900\n"
            "camera_matrix:\n  data: [1266, 0, 800, 0, 1266, 450, 0, 0, 1]\n"
            "distortion_model: mei\ndistortion_coefficients:\n  data: [0.1, 0, 0, 0]\n",
            "distortion_model 'mei' is not supported",
        ),
    ],
)
def test_bad_camera_files_name_the_file_and_the_problem(tmp_path, text, fragment):
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=fragment) as info:
        read_camera_file(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("name", "text", "fragment"),
    [
        (
            "broken.xml",
            '<?xml version="1.0"?>\n<opencv_storage>\n<camera_matrix type_id="opencv-matrix">',
            "OpenCV cannot parse",
        ),
        (
            "scalar.yaml",
            "%YAML:1.0\n---\nimage_width: 1600\nimage_height: 900\ncamera_matrix: 5\n",
            "camera_matrix",
        ),
    ],
)
def test_broken_opencv_files_are_input_errors(tmp_path, name, text, fragment):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InputError, match=fragment) as info:
        read_camera_file(path)
    assert str(path) in str(info.value)


def test_yaml_numbers_without_a_dot_are_numbers(tmp_path):
    # YAML 1.1 (PyYAML) reads 1.266e3 as a float but 1266e0 as a string.
    path = tmp_path / "cam.yaml"
    path.write_text("width: 1600\nheight: 900\nfx: 1266e0\nfy: 1.266e+3\ncx: 800\ncy: 450\n")
    camera = read_camera_file(path)
    assert camera.fx == camera.fy == 1266.0


def test_a_fisheye_camera_from_each_format(tmp_path):
    import cv2

    D = [0.05, -0.01, 0.003, -0.001]
    ours = tmp_path / "ours.yaml"
    write_camera_file(ours, _cam(distortion=tuple(D), fisheye=True))
    ros = tmp_path / "ros.yaml"
    ros.write_text(
        "image_width: 1600\nimage_height: 900\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [1266.0, 0.0, 816.3, 0.0, 1266.0, 491.5, 0.0, 0.0, 1.0]\n"
        f"distortion_model: equidistant\ndistortion_coefficients:\n  rows: 1\n  cols: 4\n  data: {D}\n"
    )
    opencv = tmp_path / "opencv.yaml"
    fs = cv2.FileStorage(str(opencv), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1600)
    fs.write("image_height", 900)
    fs.write("camera_matrix", _cam().K)
    fs.write("distortion_model", "fisheye")
    fs.write("distortion_coefficients", np.array([D]))
    fs.release()
    cameras = [read_camera_file(p, defaults={"camera_height": 1.5}) for p in (ours, ros, opencv)]
    assert all(c == cameras[0] for c in cameras) and cameras[0].fisheye and cameras[0].distortion == tuple(D)
    plain = tmp_path / "plain.yaml"
    write_camera_file(plain, _cam(distortion=tuple(D)))
    assert not read_camera_file(plain).fisheye  # four coefficients alone are OpenCV's standard model


def test_undistortion_undoes_fisheye_distortion():
    import cv2

    camera = _cam(
        cx=799.5, cy=449.5, fx=900.0, fy=900.0, distortion=(0.08, -0.02, 0.004, -0.001), fisheye=True
    )
    v, u = np.mgrid[0:900, 0:1600]
    ideal = ((((u // 50) + (v // 50)) % 2) * 255).astype(np.uint8)
    ideal_rgb = np.repeat(ideal[..., None], 3, axis=2)
    points = np.stack([u.ravel(), v.ravel()], -1).astype(np.float64)
    D = np.array(camera.distortion)
    ideal_xy = cv2.fisheye.undistortPoints(points[:, None], camera.K, D, P=camera.K)[:, 0]
    maps = [ideal_xy[:, i].reshape(900, 1600).astype(np.float32) for i in (0, 1)]
    distorted = cv2.remap(ideal_rgb, *maps, cv2.INTER_LINEAR)
    restored = Undistorter(camera)(distorted)
    inner = (slice(150, 750), slice(300, 1300))
    before = np.mean(distorted[inner] != ideal_rgb[inner])
    after = np.mean(np.abs(restored[inner].astype(int) - ideal_rgb[inner]) > 64)
    assert before > 0.15 and after < 0.05
    # The standard model with the same numbers is another lens: it does not restore the image.
    wrong = Undistorter(_cam(cx=799.5, cy=449.5, fx=900.0, fy=900.0, distortion=camera.distortion))(distorted)
    assert np.mean(np.abs(wrong[inner].astype(int) - ideal_rgb[inner]) > 64) > 0.15


def test_an_image_of_another_size_is_refused_unless_it_is_a_scaled_copy():
    camera = _cam()
    half = camera.for_image((450, 800))
    np.testing.assert_allclose(half.K[0], [633.0, 0.0, (816.3 + 0.5) / 2 - 0.5])
    with pytest.raises(InputError, match="x.png: the image is 1280x960 .* for 1600x900"):
        camera.for_image((960, 1280), source="x.png")


def test_undistortion_undoes_opencv_distortion():
    import cv2

    camera = _cam(cx=799.5, cy=449.5, distortion=(-0.25, 0.08, 0.0, 0.0, 0.0))
    # A checkerboard of the ideal pinhole, then distorted the way the lens would (OpenCV's model).
    v, u = np.mgrid[0:900, 0:1600]
    ideal = ((((u // 50) + (v // 50)) % 2) * 255).astype(np.uint8)
    ideal_rgb = np.repeat(ideal[..., None], 3, axis=2)
    points = np.stack([u.ravel(), v.ravel()], -1).astype(np.float64)
    # Where each distorted pixel comes from in the ideal image: undistortPoints maps distorted -> ideal.
    ideal_xy = cv2.undistortPoints(points[:, None], camera.K, np.array(camera.distortion), P=camera.K)[:, 0]
    map_x = ideal_xy[:, 0].reshape(900, 1600).astype(np.float32)
    map_y = ideal_xy[:, 1].reshape(900, 1600).astype(np.float32)
    distorted = cv2.remap(ideal_rgb, map_x, map_y, cv2.INTER_LINEAR)
    restored = Undistorter(camera)(distorted)
    inner = (slice(150, 750), slice(300, 1300))
    before = np.mean(distorted[inner] != ideal_rgb[inner])
    after = np.mean(np.abs(restored[inner].astype(int) - ideal_rgb[inner]) > 64)
    assert before > 0.15 and after < 0.05


def test_crop_keeps_the_horizon_where_training_had_it_and_the_near_road_in_view():
    # Level 1600x900 camera: full width, 480 rows, the horizon (cy) at half the window's height.
    view = Framing((192, 640), "crop").view(_cam(cy=449.5))
    assert (view.left, view.width, view.height) == (0, 1600, 480)
    assert abs((449.5 - view.top) / 480 - 0.5) < 0.01
    # K follows the crop and the resize exactly: a pixel's ray is the same in both images.
    u, v = 1000.0, 700.0  # an input pixel
    x_in = ((u - 816.3) / 1266.0, (v - 449.5) / 1266.0)
    ug = (u - view.left + 0.5) * 640 / 1600 - 0.5
    vg = (v - view.top + 0.5) * 192 / 480 - 0.5
    K = view.K
    np.testing.assert_allclose(((ug - K[0, 2]) / K[0, 0], (vg - K[1, 2]) / K[1, 1]), x_in, atol=1e-12)
    # A camera pitched 5 deg down: its horizon is high, the window moves up but keeps the road
    # 10 m ahead inside it.
    pitched = _cam(cy=449.5, pitch_deg=5.0)
    view = Framing((192, 640), "crop").view(pitched)
    assert view.top + view.height >= pitched.road_row(10.0)
    # A very wide image keeps its full height and loses columns about the principal point.
    wide = Camera(700.0, 700.0, 1000.0, 150.0, 2000, 300)
    view = Framing((192, 640), "crop").view(wide)
    assert (view.top, view.height, view.width) == (0, 300, 1000) and view.left == 500


def test_pad_shows_the_whole_image_and_marks_the_padding():
    camera = _cam(cy=449.5)
    view = Framing((192, 640), "pad").view(camera)
    assert view.height == 900 and view.width == 3000 and view.left < 0
    valid = view.valid_grid()
    assert valid[:, 320].all() and not valid[:, 0].any()
    # The network sees the image part, resized onto the grid pixels it covers, black beside it.
    image = np.full((900, 1600, 3), 7, dtype=np.uint8)
    window = view.window(image)
    assert window.shape == (900, 1600, 3)
    grid_image = view.to_grid(window)
    assert grid_image.shape == (192, 640, 3)
    assert grid_image[~valid].max() == 0 and grid_image[valid].min() == 7
    r0, r1, c0, c1 = view.grid_part
    assert (r0, r1) == (0, 192) and abs((c1 - c0) - 640 * 1600 / 3000) <= 1
    back = view.to_image(np.ones((192, 640), dtype=np.float32))
    assert back.shape == (900, 1600) and np.isfinite(back).all()
    # K of the grid is the image part's: a pixel of the image and its grid pixel see one ray.
    u, v = 1000.0, 700.0
    ug = c0 + (u + 0.5) * (c1 - c0) / 1600 - 0.5
    vg = (v + 0.5) * 192 / 900 - 0.5
    K = view.K
    ray = ((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy)
    np.testing.assert_allclose(((ug - K[0, 2]) / K[0, 0], (vg - K[1, 2]) / K[1, 1]), ray, atol=1e-12)


def test_squash_is_the_whole_image():
    view = Framing((192, 640), "squash").view(_cam())
    assert (view.top, view.left, view.height, view.width) == (0, 0, 900, 1600)
    json.dumps(view.camera.as_dict())


def test_focal_framing_shows_the_network_its_training_focal_length():
    # KITTI's own camera: the window is KITTI's image (to a pixel), as in training.
    kitti = Camera(721.5377, 721.5377, 609.5593, 172.854, 1242, 375)
    view = Framing((192, 640), "focal").view(kitti)
    assert (view.top, view.left, view.height, view.width) == (0, 0, 375, 1242)
    # A KITTI-sized image whose principal point is far off its centre (a cut of a larger one)
    # keeps its window where K puts it: the principal point 49% across the window.
    off_centre = Camera(721.5377, 721.5377, 300.0, 172.854, 1242, 375)
    view = Framing((192, 640), "focal").view(off_centre)
    assert abs(view.left - (300.5 - 0.491 * view.width)) <= 1 and view.left < -300
    narrow_lens = _cam(fx=2170.0, fy=2170.0, cx=967.5, cy=607.5, width=1936, height=1216)
    wide_lens = Camera(554.0, 554.0, 959.5, 539.5, 1920, 1080, pitch_deg=3.0)
    for camera, narrow in ((narrow_lens, True), (wide_lens, False)):
        view = Framing((192, 640), "focal").view(camera)
        K = view.K
        # Monodepth2's normalised K: the objects the size, the road rows where, training had them.
        assert abs(K[0, 0] / 640 - 0.58) < 0.002 and abs(K[1, 1] / 192 - 1.92) < 0.01
        horizon = K[1, 2] - K[1, 1] * math.tan(math.radians(camera.pitch_deg))
        assert abs((horizon + 0.5) / 192 - 0.461) < 0.01
        valid = view.valid_grid()
        if narrow:  # a 48 deg lens fills half the grid's width, black beside it
            assert 0.4 < valid[100].mean() < 0.6 and not valid[:, 0].any()
        else:  # a 120 deg lens is cropped to the grid's 81 deg
            assert valid.all() and view.left > 0 and view.top > 0
        depth = view.to_image(np.ones((192, 640), dtype=np.float32))
        assert depth.shape == camera.size and np.isfinite(depth).any()
    with pytest.raises(InputError, match="training_focal"):
        Framing((192, 640), "focal", training_focal=(0.0, 1.92))


def test_focal_framing_never_pads_under_the_road():
    """A near-square narrow lens (2464x2056, f 3894): the training placement of the horizon would
    put the window's bottom 67 rows below the image, a black band where the road is. The window
    moves up instead: the grid's bottom row is image, every row of the image's road is shown."""
    lens = Camera(3894.0, 3894.0, 1231.5, 1027.5, 2464, 2056)
    view = Framing((192, 640), "focal").view(lens)
    assert view.top + view.height == 2056 and view.top > 0
    valid = view.valid_grid()
    assert valid[-1].any() and valid[:, valid.shape[1] // 2].all()
    # A lens that leaves room below keeps the training placement (KITTI's 46% down).
    kittiish = Camera(1266.0, 1266.0, 799.5, 449.5, 1600, 900)
    view = Framing((192, 640), "focal").view(kittiish)
    assert view.top + view.height < 900
    assert abs((449.5 + 0.5 - view.top) / view.height - 0.461) < 0.01


def test_fit_framing_shows_the_whole_image_at_the_training_focal_on_a_grid_of_its_own():
    """``fit``: the grid is the image at the training focal length, to multiples of 32, one resize
    factor for both axes (no stretch, no padding), the focal on the grid near the training one."""
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model
    from roadscale.road_sources import road_source_from_spec

    cases = [  # camera, the grid fit gives it
        (Camera(3894.0, 3894.0, 1231.5, 1027.5, 2464, 2056), (192, 224)),  # near-square, narrow
        (Camera(721.5, 721.5, 249.5, 172.9, 500, 375), (192, 256)),  # KITTI's focal, 4:3
        (Camera(1266.0, 1266.0, 799.5, 449.5, 1600, 900), (256, 480)),  # a taller field of view
        (Camera(721.5377, 721.5377, 609.5593, 172.854, 1242, 375), (192, 640)),  # KITTI's own
    ]
    for camera, grid in cases:
        view = Framing((192, 640), "fit").view(camera)
        assert view.grid == grid and not view.padded and view.valid_grid().all()
        assert abs(view.K[0, 0] / (0.58 * 640) - 1) < 0.08 and view.K[0, 0] == pytest.approx(
            view.K[1, 1], rel=0.01
        )
        r0, r1, c0, c1 = view.part
        assert (r1 - r0 == camera.height) or (
            c1 - c0 == camera.width
        )  # one side whole, the other cut a little
    # A very wide image is capped at four times the network's pixels; a tiny one is refused.
    wide = Framing((192, 640), "fit").view(Camera(300.0, 300.0, 1919.5, 1079.5, 3840, 2160))
    assert wide.grid[0] * wide.grid[1] <= 4 * 192 * 640 and wide.grid[0] % 32 == wide.grid[1] % 32 == 0
    with pytest.raises(InputError, match="under the 64-pixel side 'fit' needs"):
        Framing((192, 640), "fit").view(Camera(2000.0, 2000.0, 63.5, 47.5, 128, 96))
    # The network runs on the grid (torch): metric depth at the input's size.
    model = load_shipped_depth_model()
    camera = Camera(500.0, 500.0, 319.5, 239.5, 640, 480, camera_height=1.5)
    pipeline = MetricDepthPipeline(model, road_source_from_spec("ground"), camera, "fit")
    assert pipeline.view.grid != (model.height, model.width)
    image = np.random.default_rng(1).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    result = pipeline.run([image])[0]
    assert result.disparity.shape == pipeline.view.grid == result.road_mask.shape


def test_fit_framing_on_an_exported_backend_is_refused_in_one_line(tmp_path, capfd):
    from PIL import Image

    from roadscale.cli import main

    image = tmp_path / "frame.png"
    Image.fromarray(np.zeros((96, 320, 3), np.uint8)).save(image)
    out = tmp_path / "out"
    argv = ["predict", str(image), "--depth-model", "shipped", "--intrinsics", "250,250,160,48", "--framing",
            "fit", "--backend", "onnx", "-o", str(out)]  # fmt: skip
    assert main(argv) == 2
    lines = capfd.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--framing fit" in lines[0] and "--backend torch or auto" in lines[0]
    assert not out.exists()


def test_auto_framing_is_focal_for_a_640_wide_network_and_crop_for_the_shipped_one():
    assert Framing((192, 640)).mode == "focal" and Framing((320, 1024)).mode == "focal"
    assert Framing((64, 192)).mode == "crop"
    assert Framing((192, 640), "crop").mode == "crop"


def test_a_padded_window_is_segmented_on_its_image_alone():
    # A narrow lens at its training focal fills half of the window: the road network is given
    # the image part at its own resolution, and its mask lands where that part is on the grid.
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model
    from roadscale.road_sources import SegmenterRoad

    class LowerHalf:  # a segmenter that calls the lower half of what it is shown road
        def road_mask(self, image):
            self.seen = image.shape
            mask = np.zeros(image.shape[:2], dtype=bool)
            mask[image.shape[0] // 2 :] = True
            return mask

    segmenter = LowerHalf()
    camera = _cam(fx=2170.0, fy=2170.0, cx=967.5, cy=607.5, width=1936, height=1216)
    framing = Framing((64, 192), "focal")
    model = load_shipped_depth_model()
    pipeline = MetricDepthPipeline(model, SegmenterRoad(segmenter, "half"), camera, framing)
    view = pipeline.view
    r0, r1, c0, c1 = view.part
    assert c1 - c0 == 1936 and view.width > 3000 and 1000 < r1 - r0 < 1216  # columns padded, rows cut
    image = np.random.default_rng(0).integers(0, 255, (1216, 1936, 3), dtype=np.uint8)
    result = pipeline.run([image])[0]
    assert segmenter.seen == (r1 - r0, 1936, 3)
    valid = view.valid_grid()
    assert not result.road_mask[~valid].any()
    columns = np.flatnonzero(valid[40])
    assert result.road_mask[50, columns].all() and not result.road_mask[10, columns].any()


def test_squash_takes_a_4_to_3_or_a_portrait_image():
    # Squashed into 192x640, a 4:3 image's pixels become 2.5x wider than tall and a portrait
    # phone video's 5.9x: the squashed camera is anisotropic by construction, not a wrong file.
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model
    from roadscale.road_sources import road_source_from_spec

    four_to_three = Camera(1100.0, 1100.0, 719.5, 539.5, 1440, 1080)
    for camera in (four_to_three, Camera(900.0, 900.0, 539.5, 959.5, 1080, 1920)):
        view = Framing((192, 640), "squash").view(camera)
        expected = (640 / camera.width) / (192 / camera.height)
        assert abs(view.camera.fx / view.camera.fy - expected) < 1e-9 and expected > 2
        u, v = 1000.0, 700.0  # an input pixel and its grid pixel see the same ray
        ug, vg = (u + 0.5) * 640 / camera.width - 0.5, (v + 0.5) * 192 / camera.height - 0.5
        K = view.K
        ray = ((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy)
        np.testing.assert_allclose(((ug - K[0, 2]) / K[0, 0], (vg - K[1, 2]) / K[1, 1]), ray, atol=1e-12)
    model = load_shipped_depth_model()
    pipeline = MetricDepthPipeline(model, road_source_from_spec("ground"), camera, "squash")
    image = np.random.default_rng(0).integers(0, 255, (1920, 1080, 3), dtype=np.uint8)
    result = pipeline.run([image])[0]
    assert result.view.to_image(result.disparity).shape == (1920, 1080)
    # A camera file's fx and fy stay within 2x of each other: further apart, one is not in pixels.
    with pytest.raises(InputError, match="differ by more than 2x"):
        Camera(1100.0, 3300.0, 719.5, 539.5, 1440, 1080)


def test_the_interval_floor_widens_with_the_share_of_the_grid_the_image_fills():
    from roadscale.calibration.floors import DEFAULT_FLOOR
    from roadscale.camera.domain import domain_gap
    from roadscale.ground import GroundDetector
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model

    model = load_shipped_depth_model()  # 64x192
    kitti = Camera(721.5, 721.5, 609.6, 172.9, 1242, 375, camera_height=1.65)
    narrow = Camera(721.5, 721.5, 249.5, 172.9, 500, 375, camera_height=1.65)  # KITTI cut to a 4:3 lens
    grid = (model.height, model.width)
    whole = domain_gap(kitti, Framing(grid, "focal").view(kitti))
    cut = domain_gap(narrow, Framing(grid, "focal").view(narrow))
    assert whole.grid_fill == 1.0 and whole.interval_widening == 1.0
    assert cut.grid_fill == pytest.approx(500 / 1242, rel=0.02)
    assert cut.interval_widening == pytest.approx(1 / np.sqrt(cut.grid_fill))
    for camera, gap in ((kitti, whole), (narrow, cut)):
        pipeline = MetricDepthPipeline(model, GroundDetector(), camera, "focal")
        assert pipeline.calibrator.interval_floor == pytest.approx(DEFAULT_FLOOR * gap.interval_widening)


def test_the_interval_widens_with_each_distance_from_the_training_camera_and_the_run_says_why():
    from dataclasses import replace

    from roadscale.camera.domain import domain_gap

    grid = (64, 192)  # the shipped network's, framed by crop (its auto): the horizon at half height
    level = Camera(0.58 * 1242, 1.92 * 375, 621.0, 187.5, 1242, 375, camera_height=1.65)  # Monodepth2's K

    def gap(camera):
        framing = Framing(grid, "crop")
        return domain_gap(camera, framing.view(camera))

    assert gap(level).interval_widening == pytest.approx(1.0) and not gap(level).far
    low, high = gap(replace(level, camera_height=1.30)), gap(replace(level, camera_height=2.0))
    assert 1.5 < low.interval_widening and 1.2 < high.interval_widening < low.interval_widening
    assert low.height_log_ratio == pytest.approx(math.log(1.30 / 1.65))
    # Pitched down 3 deg, a frame with no rows to spare: the crop cannot move the horizon, which
    # sits 3 deg above the training images' (benchmarks/interval_domain.py: metres 34% off there).
    pitched = gap(replace(level, pitch_deg=3.0))
    assert pitched.horizon_offset_deg == pytest.approx(3.0, abs=0.3)
    assert pitched.interval_widening > 4.0
    assert any(re.search(r"horizon sits 3\.\d deg above", d) for d in pitched.differences)
    # The same pitch on a 16:9 frame: crop places the horizon where training had it; the roll
    # and the mounting's warning stay.
    tall = Camera(700.0, 700.0, 639.5, 359.5, 1280, 720, camera_height=1.65, pitch_deg=3.0)
    assert abs(gap(tall).horizon_offset_deg) < 0.5 and gap(tall).interval_widening < 1.2
    rolled = gap(replace(level, roll_deg=3.0))
    assert (
        rolled.horizon_offset_deg == pytest.approx(gap(level).horizon_offset_deg)
        and rolled.interval_widening > 1.5
    )
    # A longer lens: only beyond the 1.25x that no warning names.
    assert gap(replace(level, fx=1.2 * level.fx, fy=1.2 * level.fy)).interval_widening < 1.1
    assert gap(replace(level, fx=1.7 * level.fx, fy=1.7 * level.fy)).interval_widening > 1.3


def test_each_sequence_fuses_with_its_own_jitter():
    from roadscale.temporal import fuse_groups

    rows = [{"ok": True, "scale": 10.0, "scale_low": 9.5, "scale_high": 10.5} for _ in range(20)]
    groups = ["near"] * 10 + ["far"] * 10
    fused = fuse_groups(rows, groups, "offline", {"near": 0.047, "far": 0.047 * 3})
    width = [f.scale_high - f.scale_low for f in fused]
    assert min(width[10:]) > 1.5 * max(width[:10])
    assert fuse_groups(rows, groups, "offline", 0.047)[12].scale_high == pytest.approx(fused[2].scale_high)


def test_auto_gives_way_from_crop_to_pad_for_a_lens_crop_would_magnify_over_twice():
    from roadscale.camera.framing import CROP_MAX_FOCAL_RATIO

    grid = (64, 192)  # a network narrower than 320 pixels: auto is crop
    kitti = Camera(721.5, 721.5, 609.6, 172.9, 1242, 375, camera_height=1.65)
    narrow = Camera(3894.0, 3894.0, 1231.5, 1027.5, 2464, 2056, camera_height=1.55)  # the lens
    auto, crop = Framing(grid, "auto"), Framing(grid, "crop")
    assert auto.mode == "crop" and auto.auto and not crop.auto
    assert auto.view(kitti).mode == "crop" and auto.view(kitti) == crop.view(kitti)
    assert crop.view(narrow).focal_ratio > CROP_MAX_FOCAL_RATIO
    shown = auto.view(narrow)
    assert shown.mode == "pad" and shown == Framing(grid, "pad").view(narrow)
    assert crop.view(narrow).mode == "crop"  # asked for by name, crop stays crop
    assert Framing((192, 640), "auto").view(narrow).mode == "focal"


def test_a_camera_far_beyond_anything_the_network_saw_gets_the_widest_interval_not_an_error():
    from roadscale.calibration.floors import DEFAULT_JITTER, MAX_FLOOR, widened
    from roadscale.ground import GroundDetector
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model

    # K of a 360x120 camera given with 640x192 frames: the horizon 10 deg above where it belongs.
    mismatched = Camera(200.0, 200.0, 180.0, 60.0, 640, 192)
    pipeline = MetricDepthPipeline(load_shipped_depth_model(), GroundDetector(), mismatched)
    assert pipeline.domain_gap.interval_widening > 20
    assert pipeline.calibrator.interval_floor == MAX_FLOOR
    assert widened(DEFAULT_JITTER, 30.0) == MAX_FLOOR
    assert widened(DEFAULT_JITTER, 2.0) == pytest.approx(2 * DEFAULT_JITTER)
