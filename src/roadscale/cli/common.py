"""What every command shares: the error policy, option parsing helpers, console output.

The error policy (README, "When something goes wrong"): an expected error --
a ``RoadscaleError`` from the library, or an ``OSError``, ``EOFError``,
``UnicodeDecodeError``, ``MemoryError`` or PIL's decompression-bomb error
while reading an input -- prints one line on stderr and exits with 2. Anything
else is a bug: one line saying so and how to see the traceback (``roadscale
--debug ...`` or ``ROADSCALE_DEBUG=1``), exit 3. Messages print verbatim (no
console markup is read in them).
"""

from __future__ import annotations

import functools
import inspect
import os
import sys

import numpy as np
import typer
from PIL import Image
from rich.console import Console
from rich.table import Table

from ..calibration.result import CALIBRATION_CHOICES, CALIBRATION_KINDS, SHIFT_MIN_NETWORK_WIDTH
from ..errors import InputError, RoadscaleError
from ..evaluation.report import format_number
from ..metrics import METRIC_NAMES
from ..nominal import CAMERA_HEIGHT_RANGE
from ..validation import check_choice, check_number

console = Console(markup=False)  # messages print verbatim: "[openvino]" is text, not markup
if not console.is_terminal:
    # Piped or logged output: rich would wrap tables at 80 columns; keep Table 1 on one line a row.
    console = Console(width=160, markup=False)

EXIT_NO_SCALE = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130

_debug = {"on": os.environ.get("ROADSCALE_DEBUG", "") not in ("", "0")}


def click_class(name: str) -> type:
    """click's ``name`` class as typer uses it: recent typer vendors click (``typer._click``) and
    installs no ``click``, older typer depends on it; ``typer.BadParameter`` derives from both."""
    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == name)


CLICK_EXCEPTION = click_class("ClickException")
CLICK_USAGE_ERROR = click_class("UsageError")


def set_debug(on: bool) -> None:
    _debug["on"] = _debug["on"] or on


class UserError(InputError):
    """An expected, user-facing error: printed as one line, exit code 2."""


def one_line(text: str) -> str:
    return " ".join(str(text).split())


def say(text: str) -> None:
    """Print one line of a run's log on the console, verbatim (no markup, no highlighting)."""
    console.print(text, markup=False, highlight=False)


def error_line(message: str) -> None:
    """Print ``error: message`` on stderr as one line, verbatim."""
    sys.stderr.write(f"error: {one_line(message)}\n")
    sys.stderr.flush()


def describe_expected(exc: BaseException) -> str | None:
    """The one-line message of an expected error, or None for anything else (a bug)."""
    if isinstance(exc, RoadscaleError):
        return str(exc)
    if isinstance(exc, Image.DecompressionBombError):
        return f"an image is too large to decode safely ({exc})"
    if isinstance(exc, OSError):
        where = exc.filename if exc.filename is not None else ""
        what = exc.strerror or str(exc) or exc.__class__.__name__
        return f"{where}: {what}" if where else what
    if isinstance(exc, EOFError):
        return f"an input file ended early: it is empty or cut off ({exc or 'end of file'})"
    if isinstance(exc, UnicodeDecodeError):
        return f"an input file that should be text is not ({exc.reason} at byte {exc.start})"
    if isinstance(exc, MemoryError):
        return "out of memory: the input is too large for this machine (try fewer or smaller inputs)"
    return None


def reports_errors(fn):
    """Apply the error policy to a command (see this module's docstring), after the checks its
    options declare (``options.Check``)."""
    signature = inspect.signature(fn)

    @functools.cache
    def checks() -> list:
        from .options import declared_checks  # options builds on this module's checks: a cycle

        return declared_checks(fn)  # at the first call: the hints resolve once the module is whole

    def check_options(args, kwargs) -> None:
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        for name, option, check in checks():
            check(option, bound.arguments[name])

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            check_options(args, kwargs)
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except KeyboardInterrupt:
            error_line("interrupted; finished outputs are kept, rerun with --resume to continue")
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except Exception as exc:
            if isinstance(exc, CLICK_EXCEPTION):
                raise
            message = describe_expected(exc)
            if message is not None:
                error_line(message)
                raise typer.Exit(EXIT_BAD_INPUT) from None
            if _debug["on"]:
                raise
            error_line(
                f"internal error ({exc.__class__.__name__}: {exc}); this is a bug in roadscale. "
                "Rerun with 'roadscale --debug ...' (or ROADSCALE_DEBUG=1) to see the traceback."
            )
            raise typer.Exit(EXIT_INTERNAL) from None

    return wrapper


def parse_intrinsics(text: str) -> np.ndarray:
    """'fx,fy,cx,cy' -> (3, 3) K."""
    try:
        fx, fy, cx, cy = (float(v) for v in text.replace(" ", "").split(","))
    except ValueError:
        raise UserError(f"--intrinsics must be 'fx,fy,cx,cy' (four numbers), got {text!r}") from None
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    if not np.all(np.isfinite(K)) or fx <= 0 or fy <= 0:
        raise UserError(f"--intrinsics must be finite with positive focal lengths, got {text!r}")
    return K


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """'HxW' -> (H, W)."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"{option}: a size must be 'HxW' such as 192x640, got {text!r}") from None
    if h <= 0 or w <= 0:
        raise UserError(f"{option}: a size must be positive, got {text!r}")
    if h > 20000 or w > 20000:
        raise UserError(f"{option}: {text!r} is larger than 20000 pixels a side")
    return h, w


def check_height(value: float) -> float:
    low, high = CAMERA_HEIGHT_RANGE
    if not np.isfinite(value) or not low <= value <= high:
        raise UserError(f"--camera-height must be {low:g}-{high:g} metres above the road, got {value}")
    return value


def check_range(option: str, value, low=None, high=None, *, low_open=False, allow_none=False):
    """``validation.check_number`` for an option (None allowed with ``allow_none``); the value back."""
    if value is None:
        if allow_none:
            return value
        raise UserError(f"{option} needs a value")
    check_number(option, value, low, high, low_open=low_open)
    return value


def calibration_option(default: str):
    """The ``--calibration`` option of the verbs that calibrate a road (``calibration.CALIBRATION_KINDS``)."""
    kinds = "; ".join(f"'{kind}': {what}" for kind, what in CALIBRATION_KINDS.items())
    auto = f"; 'auto': scale+shift for networks {SHIFT_MIN_NETWORK_WIDTH} or more pixels wide, else scale"
    return typer.Option(
        default, help=f"What the road calibrates: {kinds}{auto if default == 'auto' else ''}."
    )


def check_calibration(value: str) -> str:
    """``value`` if it names a ``CalibrationKind``, else a one-line error listing them."""
    return check_choice("--calibration", value, CALIBRATION_CHOICES)


def check_video_span(start: float, end: float | None) -> None:
    """--start (>= 0) and --end (after it, or None: to the end), seconds of a video."""
    check_range("--start", start, 0, None)
    check_range("--end", end, 0, None, low_open=True, allow_none=True)
    if end is not None and end <= start:
        raise UserError(f"--end {end:g} must be after --start {start:g} (seconds)")


def print_metrics_table(rows: dict, title: str, bold: str | None = None, with_paper: bool = True) -> None:
    """Table 1 on the console: row key -> ``evaluation.RowSummary`` (with ``with_paper``, the paper's
    value in brackets where a row has one)."""
    table = Table(title=title, show_edge=False)
    table.add_column("row")
    table.add_column("frames", justify="right")
    for m in METRIC_NAMES:
        table.add_column(m, justify="right")
    for key, row in rows.items():
        cells = []
        for j, value in enumerate(row.errors.as_tuple()):
            ours = "n/a" if row.frames_used == 0 else format_number(value)
            cells.append(ours + (f" [{row.paper[j]:.3f}]" if with_paper and row.paper else ""))
        used = f"{row.frames_used}/{row.frames_total}"
        table.add_row(row.label or key, used, *cells, style="bold" if key == bold else None)
    console.print(table)
