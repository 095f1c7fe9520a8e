"""Speed from what the car records (issue 28 item 4): GPX tracks, NMEA 0183 logs and a bag's odometry,
their clocks tied to the frames' (a video's creation time, a bag's stamps, --speed-offset), and
calibrate-height giving the same height from each as from the equivalent CSV."""

from __future__ import annotations

import subprocess
import sys
from datetime import UTC, datetime

import numpy as np
import pytest

from roadscale.errors import InputError
from roadscale.odometry import FrameClock, SpeedTrack, onto_frames_clock, read_speed
from roadscale.odometry.gnss import ground_distance, nmea_checksum_ok

T0 = datetime(2026, 6, 1, 10, 0, 0, tzinfo=UTC).timestamp()
METRES_PER_DEGREE_AT_EQUATOR = 111319.49  # of longitude on WGS 84 (a * pi / 180)


def _iso(t: float) -> str:
    return datetime.fromtimestamp(t, UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _sentence(body: str) -> str:
    value = 0
    for char in body:
        value ^= ord(char)
    return f"${body}*{value:02X}"


def _rmc(t: float, speed: float, status: str = "A") -> str:
    stamp = datetime.fromtimestamp(t, UTC)
    clock = stamp.strftime("%H%M%S.") + f"{stamp.microsecond // 10000:02d}"
    return _sentence(f"GPRMC,{clock},{status},0000.0000,N,00000.0000,E,{speed / 0.514444:.4f},90.0,"
                     f"{stamp.strftime('%d%m%y')},,,A")  # fmt: skip


def _gpx(times, speed: float, *, with_speed: bool = False) -> str:
    """A GPX 1.1 track moving east along the equator at ``speed`` m/s."""
    points = []
    for t in times:
        lon = (t - times[0]) * speed / METRES_PER_DEGREE_AT_EQUATOR
        extra = f"<speed>{speed}</speed>" if with_speed else ""
        points.append(
            f'<trkpt lat="0.0" lon="{lon:.9f}"><ele>12.0</ele><time>{_iso(t)}</time>{extra}</trkpt>'
        )
    return ('<?xml version="1.0"?><gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">'
            f"<trk><trkseg>{''.join(points)}</trkseg></trk></gpx>")  # fmt: skip


def test_ground_distance_is_the_wgs84_length_of_a_degree():
    # WGS 84's tabulated lengths of one degree: latitude at the equator and about 45 deg, longitude
    # at the equator.
    assert ground_distance(np.array([0.0, 1.0]), np.array([0.0, 0.0]))[0] == pytest.approx(110574.3, rel=2e-5)
    assert ground_distance(np.array([44.5, 45.5]), np.array([0.0, 0.0]))[0] == pytest.approx(
        111132.9, rel=2e-5
    )
    assert ground_distance(np.array([0.0, 0.0]), np.array([0.0, 1.0]))[0] == pytest.approx(111319.5, rel=2e-5)
    # Across the antimeridian the step is short, not most of the way round.
    assert ground_distance(np.array([0.0, 0.0]), np.array([179.9995, -179.9995]))[0] == pytest.approx(
        111.3, rel=1e-3
    )


def test_gpx_speed_from_its_points_speed_or_from_positions(tmp_path):
    gpx = tmp_path / "drive.gpx"
    gpx.write_text(_gpx([T0 + k for k in range(11)], 10.0))
    track = read_speed(gpx)
    assert track.epoch and track.distance(T0 + 1, T0 + 9) == pytest.approx(80.0, rel=1e-4)
    assert "successive positions" in track.notes[0]
    gpx.write_text(_gpx([T0 + k for k in range(11)], 12.5, with_speed=True))
    track = read_speed(gpx)
    assert track.notes == () and track.distance(T0, T0 + 10) == pytest.approx(125.0)
    for text, fragment in [
        (_gpx([T0], 10.0), "1 track point(s)"),
        (_gpx([T0, T0 + 2, T0 + 1], 10.0), "go backwards or repeat at point 3"),
        ("<kml></kml>", "its root element is <kml>"),
        ("<gpx><trk>", "not a GPX file (XML"),
        (
            '<gpx><trk><trkseg><trkpt lat="0" lon="0"/><trkpt lat="0" lon="1"/></trkseg></trk></gpx>',
            "without a <time>",
        ),
    ]:
        gpx.write_text(text)
        with pytest.raises(InputError, match="drive.gpx") as error:
            read_speed(gpx)
        assert fragment in str(error.value) and "\n" not in str(error.value)


def test_nmea_speed_over_ground_with_bad_sentences_skipped_and_counted(tmp_path):
    lines = [_rmc(T0 + k / 10, 10.0) for k in range(21)]
    assert nmea_checksum_ok(lines[0][1:-3], lines[0][-2:])
    lines[5] = lines[5][:-2] + ("00" if lines[5][-2:] != "00" else "11")  # a corrupted checksum
    lines[7] = _rmc(T0 + 0.7, 10.0, status="V")  # a void fix
    lines.insert(3, "$GPGGA,garbled")  # not a sentence: ignored
    log = tmp_path / "drive.log"
    log.write_text("\r\n".join(lines) + "\r\n")
    track = read_speed(log)
    assert track.epoch and len(track.times) == 19
    assert track.distance(T0, T0 + 2) == pytest.approx(20.0, rel=1e-3)
    assert track.notes == ("drive.log: skipped 1 bad checksum, 1 void fix sentences",)
    # $GPVTG (km/h) after a fix whose RMC has no speed gives that fix its speed.
    vtg = [_sentence("GPGGA,100000.00,0000.0000,N,00000.0000,E,1,08,1.0,10.0,M,0.0,M,,"),
           _sentence("GPVTG,90.0,T,,M,19.438,N,36.0,K,A")]  # fmt: skip
    log.write_text("\n".join([_rmc(T0 - 1, 10.0), *vtg, _rmc(T0 + 1, 10.0)]))
    assert read_speed(log).distance(T0 - 1, T0 + 1) == pytest.approx(20.0, rel=1e-3)
    for text, fragment in [
        ("\n".join(line[:-2] + "00" for line in lines[:4] if line.startswith("$GPRMC")), "0 speed(s)"),
        ("\n".join([_rmc(T0 + 1, 10.0), _rmc(T0, 10.0)]), "go backwards or repeat"),
        ("hello\n", None),
    ]:
        log.write_text(text)
        with pytest.raises(InputError, match="drive.log") as error:
            read_speed(log)
        assert "\n" not in str(error.value) and (fragment is None or fragment in str(error.value))


def test_the_speed_s_clock_is_tied_to_the_frames():
    utc = SpeedTrack(np.array([T0, T0 + 10]), np.array([1.0, 1.0]), epoch=True)
    into = SpeedTrack(np.array([0.0, 10.0]), np.array([1.0, 1.0]))
    # Both UTC (a bag's stamps and a GNSS log): as they are, then the offset.
    assert onto_frames_clock(utc, FrameClock(True, T0 + 3), 0.5).times.tolist() == [T0 + 0.5, T0 + 10.5]
    # A video with a creation time: that time is its 0.
    tied = onto_frames_clock(utc, FrameClock(False, 0.0, T0 - 2))
    assert tied.times.tolist() == [2.0, 12.0] and "creation time 2026-06-01T09:59:58+00:00" in tied.notes[-1]
    # A video without one: the speed's first sample is its first frame, and the log says so.
    tied = onto_frames_clock(utc, FrameClock(False), -1.5)
    assert (
        tied.times.tolist() == [-1.5, 8.5] and "first sample" in tied.notes[-1] and "-1.5 s" in tied.notes[-1]
    )
    # A CSV from 0 beside a bag's stamps: its 0 is the first frame.
    assert onto_frames_clock(into, FrameClock(True, T0 + 7)).times.tolist() == [T0 + 7, T0 + 17]
    assert onto_frames_clock(into, FrameClock(False)).notes == ()


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    """A synthetic drive at 10 m/s, 1.25 m above the road: an MP4 with a creation time, the same
    frames in one without, a ROS 2 bag of them with an odometry topic, and its camera file."""
    pytest.importorskip("rosbags", reason="the ros extra (rosbags) is not installed")
    from roadscale.io.bag import write_image_bag
    from roadscale.io.video import write_mp4
    from roadscale.synth import SynthWorld

    folder = tmp_path_factory.mktemp("drive")
    K = np.array([[518.0, 0.0, 319.5], [0.0, 518.0, 239.5], [0.0, 0.0, 1.0]])
    world = SynthWorld(seed=335, speed=1.0, camera_height=1.25)
    frames = [world.render(k, (480, 640), K, lidar=False).rgb for k in range(12)]
    write_mp4(folder / "dated.mp4", frames, 10.0, creation_time=_iso(T0))
    write_mp4(folder / "undated.mp4", frames, 10.0)
    write_image_bag(folder / "bag", frames, K, start=T0, speeds=[10.0] * len(frames))
    (folder / "cam.yaml").write_text("width: 640\nheight: 480\nfx: 518.0\nfy: 518.0\ncx: 319.5\ncy: 239.5\n"
                                     "pitch_deg: 0.0\n")  # fmt: skip
    (folder / "speed.csv").write_text("time,speed\n0,10\n2,10\n")
    return folder


def test_calibrate_height_the_same_from_a_gpx_an_nmea_log_and_a_bag_s_odometry_as_from_the_csv(
    drive, tmp_path
):
    """In one process: the library as calibrate-height runs it, on one network."""
    from roadscale.pretrained import shipped_model_folder
    from roadscale.runs.cameras import CameraChooser
    from roadscale.runs.height import plan_height_run, run_height_plan
    from roadscale.runs.inputs import discover_inputs
    from roadscale.runs.stack import StackSpec, build_stack

    stack = build_stack(StackSpec(str(shipped_model_folder())))

    def height(source, speed, **options):
        files, _ = discover_inputs([str(source)])
        chooser = CameraChooser(None if source.name == "bag" else drive / "cam.yaml")
        plan = plan_height_run(str(source), files, speed, chooser, **options)
        return run_height_plan(plan, stack.pipeline_for(plan.camera))[0].camera_height, plan.track.notes

    csv = height(drive / "undated.mp4", drive / "speed.csv")[0]
    assert csv == pytest.approx(1.25, rel=0.03)
    # An NMEA logger started 2 s before the camera, the car standing until the camera started.
    log = tmp_path / "drive.nmea"
    log.write_text("\n".join(_rmc(T0 + k / 10, 0.0 if k < 20 else 10.0) for k in range(60)))
    nmea, notes = height(drive / "undated.mp4", log, speed_offset=-2.0)
    assert nmea == pytest.approx(csv, rel=0.005) and "first sample" in notes[-1]
    with pytest.raises(InputError, match="the car must move"):  # untied: the frames fall in the standstill
        height(drive / "undated.mp4", log)
    # A GPX track (speed from its positions), tied by the MP4's creation time.
    gpx = tmp_path / "drive.gpx"
    gpx.write_text(_gpx([T0 - 3 + k for k in range(8)], 10.0))
    dated_csv = height(drive / "dated.mp4", drive / "speed.csv")[0]
    assert height(drive / "dated.mp4", gpx)[0] == pytest.approx(dated_csv, rel=0.005)
    # The bag: its odometry topic (no --speed), and a CSV from its first frame, give one height.
    bag_odometry, notes = height(drive / "bag", None)
    bag_csv = height(drive / "bag", drive / "speed.csv")[0]
    assert bag_odometry == pytest.approx(bag_csv, rel=0.005) and bag_csv == pytest.approx(1.25, rel=0.03)
    assert notes == ()


def test_calibrate_height_reads_a_gpx_on_the_video_s_creation_time_and_a_bag_s_own_odometry(drive, tmp_path):
    """The command as a user types it: the clocks' tie said, a camera file written; bad input one line."""
    from roadscale.camera import read_camera_file

    def run(*args: str):
        return subprocess.run([sys.executable, "-m", "roadscale", "calibrate-height", *args, "--depth-model",
                               "shipped"], capture_output=True, text=True, timeout=300)  # fmt: skip

    gpx = tmp_path / "drive.gpx"
    gpx.write_text(_gpx([T0 - 3 + k for k in range(8)], 10.0))
    out = tmp_path / "cam.yaml"
    proc = run(
        str(drive / "dated.mp4"), "--speed", str(gpx), "--camera", str(drive / "cam.yaml"), "-o", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    assert (
        "speed: the video's creation time 2026-06-01T10:00:00+00:00 taken as its first frame" in proc.stdout
    )
    assert read_camera_file(out).camera_height == pytest.approx(1.25, rel=0.03)
    proc = run(str(drive / "bag"), "-o", str(tmp_path / "bag.yaml"))
    assert proc.returncode == 0, proc.stderr
    assert read_camera_file(tmp_path / "bag.yaml").camera_height == pytest.approx(1.25, rel=0.03)
    # Bad input: one line, exit 2, nothing written.
    late = tmp_path / "late.gpx"
    late.write_text(_gpx([T0 + 5 + k for k in range(8)], 10.0))
    cases = [
        (
            (str(drive / "dated.mp4"), "--speed", str(late), "--camera", str(drive / "cam.yaml")),
            "--speed-offset",
        ),
        ((str(drive / "undated.mp4"), "--camera", str(drive / "cam.yaml")), "give --speed"),
        (
            (str(drive / "bag"), "--speed-topic", "/gps"),
            "no speed (Odometry, TwistStamped or NavSatFix) topic /gps",
        ),
        (
            (
                str(drive / "undated.mp4"),
                "--speed",
                str(gpx),
                "--speed-topic",
                "/odom",
                "--camera",
                str(drive / "cam.yaml"),
            ),
            "is no bag",
        ),
    ]
    for args, fragment in cases:
        proc = run(*args, "-o", str(tmp_path / "bad.yaml"))
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and fragment in lines[0], proc.stderr
        assert not (tmp_path / "bad.yaml").exists()
