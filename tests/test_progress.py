"""Progress where the output is not a terminal: lines, not nothing (tqdm turns itself off there)."""

import io

from helpers import run_predict

from roadscale.cli.progress import LineProgress


def test_line_progress_says_done_of_total_the_rate_and_the_time_left():
    out = io.StringIO()
    with LineProgress(40, "predict", every=0.0, stream=out) as bar:
        bar.update(10)
        bar.update(30)
    lines = out.getvalue().splitlines()
    assert (
        lines[0].startswith("predict: 10/40 frames, ")
        and "frames/s, about" in lines[0]
        and lines[0].endswith("s left")
    )
    assert lines[-1].startswith("predict: 40/40 frames, ") and "left" not in lines[-1]
    quiet = io.StringIO()
    with LineProgress(None, "predict", every=3600.0, stream=quiet) as bar:
        bar.update(3)
    assert quiet.getvalue().startswith("predict: 3 frames, ")  # the closing line alone
    failed = io.StringIO()
    try:
        with LineProgress(5, "predict", stream=failed) as bar:
            bar.update(2)
            raise ValueError
    except ValueError:
        pass
    assert failed.getvalue() == ""  # a failed run's error line is its last


def test_predict_without_a_terminal_reports_progress(tmp_path):
    from live_server import synthetic_frames
    from PIL import Image

    for k, frame in enumerate(synthetic_frames()[:3]):
        Image.fromarray(frame).save(tmp_path / f"{k}.png")
    shipped = ["--intrinsics", "200,200,160,48", "--depth-model", "shipped"]
    proc = run_predict(tmp_path, *shipped, "-o", tmp_path / "o")  # its stderr is a pipe
    assert proc.returncode == 0, proc.stderr
    assert "predict: 3/3 frames, " in proc.stderr
