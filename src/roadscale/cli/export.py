"""`roadscale export-onnx`: a depth checkpoint as one ONNX file (any runtime can load it)."""

from __future__ import annotations

from pathlib import Path

import typer

from ..io.paths import check_output_file
from .common import UserError, console, reports_errors

# torch imported where used: the command line starts, and the numpy core runs, without loading it. ONNX
# Runtime (optional extras) imported where used: a plain install runs without it.


@reports_errors
def export_onnx(
    depth_model: str = typer.Option(
        ...,
        help="Monodepth2-style checkpoint folder (encoder.pth, depth.pth), an official release's "
        "name (downloaded once) or shipped (the package's own).",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="The .onnx file to write."),
    arch: str = typer.Option(None, help="Insist on an architecture (default: read from the checkpoint)."),
    check: bool = typer.Option(True, help="Run the export with ONNX Runtime and compare it with torch."),
):
    """Export the depth network: input (B, 3, H, W) RGB in [0, 1], output (B, 1, H, W) sigmoid disparity."""
    from ..networks.backends import require_packages
    from ..networks.downloads import resolve_depth_model

    folder = resolve_depth_model(depth_model, "--depth-model", fetch=False)  # a folder, a release or shipped
    inputs = [folder / name for name in ("encoder.pth", "depth.pth")] if folder is not None else []
    check_output_file(out, "--out", inputs=inputs, suffixes=(".onnx",))
    require_packages("export-onnx", ("onnx",) + (("onnxruntime",) if check else ()), "onnx")
    import torch

    from ..networks import load_depth_model
    from ..networks.backends import export_onnx as export

    model = load_depth_model(resolve_depth_model(depth_model, "--depth-model", fetch=True), arch=arch)
    example = torch.rand(2, 3, model.height, model.width, generator=torch.Generator().manual_seed(0))
    export(model, example[:1], out, pick=lambda outputs: outputs[0])
    size = f"{model.height}, {model.width}"
    line = (
        f"wrote {out}: {model.arch}, input 'input' (B, 3, {size}), output 'output' (B, 1, {size}) disparity"
    )
    if check:
        import onnxruntime as ort

        session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
        onnx_out = session.run(None, {"input": example.numpy()})[0]
        with torch.no_grad():
            torch_out = model(example)[0].numpy()
        difference = float(abs(onnx_out - torch_out).max())
        if difference > 1e-4:
            raise UserError(
                f"{out}: the export differs from torch by {difference:.2e} (> 1e-4); not to be used"
            )
        line += f"; ONNX Runtime matches torch within {difference:.1e} on a batch of 2"
    console.print(line, markup=False, highlight=False)


__all__ = ["export_onnx"]
