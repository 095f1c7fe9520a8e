"""The command line: parses arguments and calls the library, nothing more."""

from __future__ import annotations

import sys

import typer

from .adapt import adapt
from .calibrate import calibrate
from .calibrate_height import calibrate_height
from .common import (
    CLICK_EXCEPTION,
    CLICK_USAGE_ERROR,
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    error_line,
    set_debug,
)
from .demo import demo
from .evaluate import evaluate, export_gt
from .export import export_onnx
from .predict import predict
from .synth import synth
from .train import train

app = typer.Typer(
    name="roadscale",
    help="Metric depth from a self-supervised monocular depth network, calibrated on the road.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=True,
)


@app.callback()
def _root(
    debug: bool = typer.Option(
        False, "--debug", help="Show the Python traceback of an internal error (also ROADSCALE_DEBUG=1)."
    ),
) -> None:
    """Metric depth from a self-supervised monocular depth network, calibrated on the road.

    Exit codes: 0 done; 1 calibrate got no scale; 2 bad input (one line on stderr, nothing
    half-written); 3 internal error (a bug: rerun with --debug for the traceback).
    """
    set_debug(debug)


app.command()(demo)
app.command()(calibrate)
app.command("calibrate-height")(calibrate_height)
app.command()(evaluate)
app.command()(predict)
app.command()(adapt)
app.command()(synth)
app.command()(train)
app.command("export-gt")(export_gt)
app.command("export-onnx")(export_onnx)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; usage errors are one line too (``error: ...``, exit 2)."""
    command = typer.main.get_command(app)
    try:
        code = command.main(args=argv, prog_name="roadscale", standalone_mode=False)
    except CLICK_EXCEPTION as exc:
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            sys.stdout.write(ctx.get_help() + "\n")
            code = EXIT_BAD_INPUT
        elif isinstance(exc, CLICK_USAGE_ERROR):
            name = " ".join(ctx.command_path.split()[1:]) if ctx is not None else ""
            error_line(f"{exc.format_message()} (see 'roadscale {name + ' ' if name else ''}--help')")
            code = EXIT_BAD_INPUT
        else:
            error_line(exc.format_message())
            code = exc.exit_code
    except typer.Abort:
        error_line("aborted")
        code = EXIT_INTERRUPTED
    except typer.Exit as exc:
        code = exc.exit_code
    code = 0 if code is None else code
    if argv is None:
        sys.exit(code)
    return code


__all__ = ["app", "main"]
