"""The command line: parses arguments and calls the library, nothing more."""

from __future__ import annotations

import typer

from .calibrate import calibrate
from .demo import demo
from .evaluate import evaluate, export_gt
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
def _root() -> None:
    """Metric depth from a self-supervised monocular depth network, calibrated on the road."""


app.command()(demo)
app.command()(calibrate)
app.command()(evaluate)
app.command()(predict)
app.command()(synth)
app.command()(train)
app.command("export-gt")(export_gt)


def main() -> None:
    app()


__all__ = ["app", "main"]
