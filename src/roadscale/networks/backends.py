"""Inference backends: a network's forward on PyTorch, ONNX Runtime or OpenVINO (CPU).

``export_onnx`` writes a module as ONNX (opset 17, a dynamic batch axis); ``BackendNetwork``
runs a network with ONNX Runtime (from that export) or OpenVINO (converted from the torch
module) behind the same call as the torch module (a (B, C, H, W) float tensor in, the chosen
output out), and ``compile_depth_model`` gives a ``DepthModel`` whose inference runs there.
Exports and conversions are cached by the weights' content in ``$ROADSCALE_CACHE/onnx/`` and
``$ROADSCALE_CACHE/openvino/`` (one costs 1-5 s; a cached one about 0.1 s).

Measured on this project's 2-core CPU, RT-MonoDepth-S at 640x192, batch 1, outputs within
1.1e-6 of torch on a real frame: torch 66 ms, ONNX Runtime 53 ms, OpenVINO 39 ms (``benchmarks/chain.py``
measures them side by side); the default on CPU is the fastest installed, in that order.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import os
import shutil
import sys
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..errors import InputError, require_packages
from ..io import write_bytes, write_text
from ..io.paths import files_sha256
from .weights import cache_dir

# ONNX Runtime, OpenVINO (optional extras) imported where used: a plain install runs without them.

__all__ = [
    "BACKENDS",
    "RUNTIMES",
    "Runtime",
    "BackendNetwork",
    "available_backends",
    "compile_depth_model",
    "default_backend",
    "export_onnx",
    "module_identity",
    "require_packages",
]


@dataclass(frozen=True)
class Runtime:
    """One inference backend: its name (``--backend``), the packages it needs, the extra that
    installs them, and whether it runs on a GPU. ``load`` gives the callable that runs a module's
    forward there (a (B, C, H, W) float tensor in, the picked output tensor out)."""

    name: str
    packages: tuple[str, ...]
    extra: str
    gpu: bool = False

    def load(self, module: nn.Module, example: torch.Tensor, pick, tag: str, threads: int, say):
        raise NotImplementedError


class _TorchRuntime(Runtime):
    def load(self, module, example, pick, tag, threads, say):
        def run(x: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                return pick(module(x))

        return run


class _OnnxRuntime(Runtime):
    def load(self, module, example, pick, tag, threads, say):
        import onnxruntime as ort

        try:
            onnx_path = _cached_export(module, example, pick, tag, say)
        except InputError:
            raise
        except Exception as exc:  # the exporter's many error types: a network it cannot trace
            raise InputError(
                f"{tag}: the ONNX exporter cannot export this network ({exc.__class__.__name__}); "
                "use --backend openvino or torch"
            ) from None
        options = ort.SessionOptions()
        if threads:
            options.intra_op_num_threads = threads
        session = ort.InferenceSession(str(onnx_path), options, providers=["CPUExecutionProvider"])
        return _array_runtime(lambda array: session.run(None, {"input": array})[0])


class _OpenVinoRuntime(Runtime):
    def load(self, module, example, pick, tag, threads, say):
        import openvino as ov

        config: dict = {"INFERENCE_NUM_THREADS": threads} if threads else {}
        # f32 inference: keeps outputs within 1e-4 of torch (bf16 would not).
        config["INFERENCE_PRECISION_HINT"] = "f32"
        compiled = ov.Core().compile_model(_cached_openvino(module, example, pick, tag, say), "CPU", config)
        request = compiled.create_infer_request()
        return _array_runtime(lambda array: request.infer({0: array})[compiled.output(0)])


def _array_runtime(infer):
    """A tensor-in, tensor-out callable around a runtime that takes and gives numpy arrays."""

    def run(x: torch.Tensor) -> torch.Tensor:
        array = np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float32)
        return torch.from_numpy(np.array(infer(array), copy=True))

    return run


#: The one registry of backends (adding one: a ``Runtime`` subclass and an entry here).
RUNTIMES: dict[str, Runtime] = {
    r.name: r
    for r in (
        _TorchRuntime("torch", ("torch",), "torch", gpu=True),
        _OnnxRuntime("onnx", ("onnx", "onnxruntime"), "onnx"),
        _OpenVinoRuntime("openvino", ("openvino",), "openvino"),
    )
}
BACKENDS = tuple(RUNTIMES)
#: Fastest first, as measured on CPU (module docstring).
_CPU_PREFERENCE = ("openvino", "onnx", "torch")


def available_backends() -> tuple[str, ...]:
    """The backends whose packages are installed."""
    return tuple(b for b, r in RUNTIMES.items() if all(importlib.util.find_spec(p) for p in r.packages))


def default_backend(device: str = "cpu") -> str:
    """torch on a GPU; on CPU the fastest installed backend (OpenVINO, then ONNX Runtime, then torch)."""
    if device != "cpu":
        return "torch"
    installed = available_backends()
    return next(b for b in _CPU_PREFERENCE if b in installed)


def check_backend(name: str, device: str = "cpu") -> str:
    """``name`` if it can run here ("auto": ``default_backend``), else InputError saying what to install."""
    if name == "auto":
        return default_backend(device)
    if name not in BACKENDS:
        raise InputError(f"--backend must be auto or one of {', '.join(BACKENDS)}, got {name!r}")
    if not RUNTIMES[name].gpu and device != "cpu":
        raise InputError(f"--backend {name} runs on the CPU; use --backend torch with --device {device}")
    if name not in available_backends():
        raise InputError(f"--backend {name}: not installed; pip install 'roadscale[{RUNTIMES[name].extra}]'")
    return name


class _FirstOutput(nn.Module):
    """A module's first output as one tensor (ONNX exports tensors, not dicts)."""

    def __init__(self, module: nn.Module, pick):
        super().__init__()
        self.module = module
        self.pick = pick

    def forward(self, x):
        return self.pick(self.module(x))


def module_identity(module: nn.Module) -> str:
    """SHA-256 of a module's parameters and buffers (names, shapes, bytes)."""
    digest = hashlib.sha256()
    for name, tensor in module.state_dict().items():
        digest.update(name.encode())
        digest.update(str(tuple(tensor.shape)).encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def export_onnx(module: nn.Module, example: torch.Tensor, path: str | os.PathLike, pick=None) -> Path:
    """Write ``module`` (eval mode, CPU) as ONNX with a dynamic batch axis, atomically.

    ``pick(outputs)`` selects the tensor to export from the module's outputs (default: as is).
    """
    if importlib.util.find_spec("onnx") is None:
        raise InputError("exporting ONNX needs the onnx package: pip install 'roadscale[onnx]'")
    wrapped = _FirstOutput(module, pick or (lambda out: out)).eval().cpu()
    buffer = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and folding notes
        torch.onnx.export(
            wrapped,
            (example.cpu(),),
            buffer,
            input_names=["input"],
            output_names=["output"],
            dynamic_axes={"input": {0: "batch"}, "output": {0: "batch"}},
            opset_version=17,
            dynamo=False,
        )
    path = Path(path)
    write_bytes(path, buffer.getvalue())
    return path


def _cache_key(module: nn.Module, example: torch.Tensor, tag: str) -> str:
    text = f"{module_identity(module)}|{tuple(example.shape[1:])}|{tag}|{torch.__version__}"
    return f"{tag}-{hashlib.sha256(text.encode()).hexdigest()[:24]}"


# A cached conversion is verified before use: a file cut short by a full disk, or changed by
# anything else, would otherwise fail every later run (OpenVINO is the default on CPU). Each entry
# carries the SHA-256 of its files, written after them; an entry that does not match, or that its
# runtime cannot load, is converted again (and said so).
_DIGEST_SUFFIX = ".sha256"


def _digest_of(files: list[Path]) -> str:
    return files_sha256(files)


def _entry_is_sound(files: list[Path], digest_file: Path) -> bool:
    if not (all(f.is_file() for f in files) and digest_file.is_file()):
        return False
    try:
        return digest_file.read_text().strip() == _digest_of(files)
    except (OSError, UnicodeDecodeError):
        return False


def _discard(paths: list[Path], say) -> None:
    for path in paths:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        elif path.exists():
            path.unlink(missing_ok=True)
    say(
        f"cache: {paths[0]} failed its check (damaged, or written by an older roadscale); converting the "
        "network again"
    )


def _cached_export(module: nn.Module, example: torch.Tensor, pick, tag: str, say) -> Path:
    path = cache_dir() / "onnx" / f"{_cache_key(module, example, tag)}.onnx"
    digest = path.with_name(path.name + _DIGEST_SUFFIX)
    if path.exists() and not _entry_is_sound([path], digest):
        _discard([path, digest], say)
    if not path.is_file():
        export_onnx(module, example, path, pick)
        write_text(digest, _digest_of([path]) + "\n")
    return path


def _cached_openvino(module: nn.Module, example: torch.Tensor, pick, tag: str, say):
    """The module as an OpenVINO model, converted from torch once and cached as IR (.xml + .bin).

    OpenVINO converts the torch module itself (it needs no ONNX export, which some networks'
    shape-dependent resizing defeats); a conversion costs 1-5 s, a cached IR about 0.1 s.
    """
    import openvino as ov

    folder = cache_dir() / "openvino" / _cache_key(module, example, tag)
    xml, weights, digest = folder / "model.xml", folder / "model.bin", folder / f"model{_DIGEST_SUFFIX}"
    if folder.exists():
        if _entry_is_sound([xml, weights], digest):
            return ov.Core().read_model(str(xml))
        _discard([folder], say)
    wrapped = _FirstOutput(module, pick).eval().cpu()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        model = ov.convert_model(wrapped, example_input=example.cpu())
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.", suffix=".tmp"))
    try:
        ov.save_model(model, str(tmp / "model.xml"), compress_to_fp16=False)
        (tmp / digest.name).write_text(_digest_of([tmp / "model.xml", tmp / "model.bin"]) + "\n")
        if not folder.exists():
            os.replace(tmp, folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    # Always compile the saved IR: the model fresh from the converter compiles to other kernels
    # (outputs 1 ulp apart), and a run must give the same files whether the cache was warm or not.
    return ov.Core().read_model(str(xml))


class BackendNetwork:
    """``net(x)``: the module's (picked) output for a (B, C, H, W) float tensor, on ``backend``.

    Args:
        module: the torch module (its weights are exported once, cached by content).
        example: a (1, C, H, W) input of the size the network will see.
        backend: "torch", "onnx" or "openvino".
        pick: selects the output tensor from the module's outputs (torch and export alike).
        tag: a name for the cached export file.
        threads: CPU threads of the runtime (0: its default, every core).
        say: told when a damaged cache entry is converted again (default: stderr).
    """

    def __init__(
        self,
        module: nn.Module,
        example: torch.Tensor,
        backend: str,
        pick=None,
        tag="net",
        threads=0,
        say=None,
    ):
        self.backend = check_backend(backend, "cpu" if backend != "torch" else str(example.device.type))
        self.pick = pick or (lambda out: out)
        self.module = module
        self._run = RUNTIMES[self.backend].load(module, example, self.pick, tag, threads, say or _to_stderr)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self._run(x)


def _to_stderr(text: str) -> None:
    sys.stderr.write(text + "\n")


def compile_depth_model(model, backend: str, threads: int = 0, say=None):
    """``model`` (a ``DepthModel``) with its inference on ``backend``; the same object for "torch"."""
    backend = check_backend(backend, str(model.device.type))
    if backend == "torch":  # the module itself: no wrapper, its own device
        return model
    example = torch.zeros(1, 3, model.height, model.width)
    net = BackendNetwork(
        model.cpu().eval(),
        example,
        backend,
        pick=lambda out: out[0],
        tag=model.arch,
        threads=threads,
        say=say,
    )
    model.set_runtime(net)
    return model
