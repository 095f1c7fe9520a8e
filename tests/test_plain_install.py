"""The README's plain install, in the test environment: the extras hidden, every module and error path.

The test extras pull in packages roadscale's own dependencies do not (ray brings click, for one),
and a module that imports one of them works in the tests and breaks in a user's plain install.
Here every installed distribution outside the closure of roadscale's declared ``dependencies``
is hidden from the processes that ``plain_install_check.py`` starts (a ``sitecustomize`` on their
``PYTHONPATH`` refuses to import its modules, as if it were not installed), so an undeclared import
fails here as it would there. ``.ci/run`` also runs the same script in a real plain install.
"""

from __future__ import annotations

import importlib.metadata as metadata
import os
import subprocess
import sys
from pathlib import Path

from packaging.requirements import Requirement

HERE = Path(__file__).resolve().parent

_HIDER = '''
import os, sys

_HIDDEN = frozenset(os.environ.get("ROADSCALE_HIDE_MODULES", "").split(","))


class _Hiding:
    """A meta path finder that finds nothing of the hidden packages: ``import`` raises
    ModuleNotFoundError and ``importlib.util.find_spec`` gives None, as with no package."""

    def __init__(self, finder):
        self.finder = finder

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in _HIDDEN:
            return None
        return self.finder.find_spec(name, path, target)

    def __getattr__(self, attribute):
        return getattr(self.finder, attribute)


sys.meta_path[:] = [_Hiding(f) if hasattr(f, "find_spec") else f for f in sys.meta_path]
'''


def _closure(name: str) -> set[str]:
    """Normalised names of ``name``'s distribution and everything it requires, extras left out."""
    seen: set[str] = set()
    todo = [name]
    while todo:
        dist_name = todo.pop().lower().replace("_", "-")
        if dist_name in seen:
            continue
        seen.add(dist_name)
        try:
            requires = metadata.requires(dist_name) or []
        except metadata.PackageNotFoundError:
            continue
        for line in requires:
            requirement = Requirement(line)
            if requirement.marker is None or requirement.marker.evaluate({"extra": ""}):
                todo.append(requirement.name)
    return seen


def hidden_modules() -> list[str]:
    """Top-level modules that only distributions outside roadscale's dependency closure provide."""
    keep = _closure("roadscale")
    hidden = []
    for module, dists in metadata.packages_distributions().items():
        if module.startswith("_") and module != "_pytest":
            continue  # private helpers of kept packages (_cffi_backend, _yaml, ...)
        if not any(d.lower().replace("_", "-") in keep for d in dists):
            hidden.append(module)
    return sorted(hidden)


def test_the_extras_are_hidden_as_in_a_plain_install():
    hidden = hidden_modules()
    # What the test extra brings and the plain install lacks (typer vendors click since 0.20).
    for module in ("ray", "onnxruntime", "openvino", "transformers", "hypothesis", "pytest"):
        assert module in hidden, module
    for module in ("numpy", "torch", "typer", "av", "cv2", "yaml", "PIL", "matplotlib", "rich", "tqdm"):
        assert module not in hidden, module


def test_every_module_imports_and_every_error_is_one_line_without_the_extras(tmp_path):
    (tmp_path / "sitecustomize.py").write_text(_HIDER)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(tmp_path), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "ROADSCALE_HIDE_MODULES": ",".join(hidden_modules()),
    }
    probe = subprocess.run(
        [sys.executable, "-c", "import importlib.util as u; print(u.find_spec('numpy') is not None)"],
        env=env, capture_output=True, text=True,
    )  # fmt: skip
    hidden_ray = subprocess.run([sys.executable, "-c", "import ray"], env=env, capture_output=True, text=True)
    assert probe.stdout.strip() == "True" and hidden_ray.returncode != 0, (probe.stderr, hidden_ray.stderr)
    proc = subprocess.run(
        [sys.executable, str(HERE / "plain_install_check.py")], env=env, capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 failed" in proc.stdout
