"""The errors roadscale raises on purpose, in one dependency-free module.

Every class here derives from ``RoadscaleError``; the command line turns each
of them into one line on stderr and exit code 2. ``InputError`` is also a
``ValueError``, so code written against the numpy core's earlier
``ValueError`` keeps working.

| class | raised for |
| --- | --- |
| ``InputError`` | a bad argument, option, array or input file (what is wrong, and what to do) |
| ``CheckpointError`` | a weights file that is missing, not weights-only, or does not fit the network |
| ``OutputError`` | an unusable output path (a file for a folder, unwritable, equal to an input) |
| ``RunLockedError`` | another process is writing to the same output folder |
| ``ResumeError`` | ``--resume`` on a run made with other options or another model |
| ``DegenerateFitError`` | points that determine no plane (a result inside the calibration) |
"""

from __future__ import annotations

import importlib.util

__all__ = [
    "RoadscaleError",
    "InputError",
    "CheckpointError",
    "OutputError",
    "RunLockedError",
    "ResumeError",
    "DegenerateFitError",
    "require_packages",
]


class RoadscaleError(Exception):
    """Base of every error roadscale raises on purpose; its message is meant for the user."""


class InputError(RoadscaleError, ValueError):
    """A user-supplied value, array or file is unusable; the message says which and why."""


class CheckpointError(InputError):
    """A checkpoint file is missing, unsafe to load, or does not match the network."""


class OutputError(RoadscaleError, ValueError):
    """An output path cannot be used as asked."""


class RunLockedError(OutputError):
    """Another process holds the output folder's lock."""


class ResumeError(OutputError):
    """An output folder's run was made with other options, inputs or models than this call's."""


class DegenerateFitError(RoadscaleError, ValueError):
    """The points do not determine a plane (too few, coincident or collinear)."""


def require_packages(what: str, packages: tuple[str, ...], extra: str) -> None:
    """InputError naming the extra to install when one of ``packages`` is not installed (an optional
    dependency: OpenVINO, ONNX Runtime, Ray, rosbags)."""
    missing = [p for p in packages if importlib.util.find_spec(p) is None]
    if missing:
        raise InputError(f"{what} needs {' and '.join(missing)}: pip install 'roadscale[{extra}]'")
