"""What every command shares: the error policy, option parsing helpers, console output."""

from __future__ import annotations

import functools
import sys

import numpy as np
import typer
from rich.console import Console

from ..io import InputError

console = Console()
if not console.is_terminal:
    # Piped or logged output: rich would wrap tables at 80 columns; keep Table 1 on one line a row.
    console = Console(width=160)
err_console = Console(stderr=True, width=None if Console(stderr=True).is_terminal else 200)


class UserError(InputError):
    """An expected, user-facing error: printed as one line, exit code 2."""


def reports_errors(fn):
    """Turn expected errors into one line on stderr and exit code 2, with no traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (InputError, FileNotFoundError, FileExistsError) as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            err_console.print("interrupted; finished outputs are kept, rerun to resume")
            raise typer.Exit(130) from None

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


def parse_size(text: str) -> tuple[int, int]:
    """'HxW' -> (H, W)."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"a size must be 'HxW' such as 192x640, got {text!r}") from None
    if h <= 0 or w <= 0:
        raise UserError(f"a size must be positive, got {text!r}")
    return h, w


def check_height(value: float) -> float:
    if not np.isfinite(value) or value <= 0:
        raise UserError(f"--camera-height must be a positive number of metres, got {value}")
    return value


def is_interactive() -> bool:
    return sys.stderr.isatty()
