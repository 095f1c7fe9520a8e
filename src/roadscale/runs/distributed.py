"""Many videos or drives over a Ray cluster: one task per input, each a resumable run of its own.

``run_on_ray(job, files, out, address)`` sends every input (a video, or a folder of images) to
a Ray worker, which runs ``runs.job.run_job`` into ``out/inputs/NAME/`` (its own locked, resumable
run folder, manifest and log); the driver then writes the merged ``calibration.csv`` /
``calibration.json`` of every frame, in input order, into ``out``. Rows are those of a
single-process run over the same inputs (batches never span two inputs). A job on a GPU asks Ray
for one GPU a task; on CPU a task asks for ``cpus_per_task``.

A cluster: start Ray on each machine (``ray start --head`` on one, ``ray start
--address=HEAD:6379`` on the others), install roadscale on every machine with the same
weights at the same paths (or an official release name, fetched into each machine's cache),
put the inputs and ``out`` on storage every machine sees, and run
``roadscale predict INPUTS... --ray HEAD:6379 -o OUT``. ``--ray local`` starts a Ray on this
machine for the run.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from ..errors import InputError, RoadscaleError
from ..evaluation.job import fill_cache
from ..io.run_folder import RunFolder
from .inputs import InputFile, input_names
from .job import PredictJob, run_job
from .predict import PREDICT_OUTPUTS, PredictOutputs, write_tables

# Ray (optional extras) imported where used: a plain install runs without it.

__all__ = ["run_on_ray", "evaluate_on_ray", "RAY_OUTPUTS"]

#: What a ``--ray`` run writes in its folder: a run folder per input, the merged tables.
RAY_OUTPUTS = ("inputs", "calibration.csv", "calibration.json")


def _task(job: PredictJob, file: InputFile, folder: str, name: str, resume: bool, overwrite: bool):
    result = run_job(job, [file], folder, resume=resume, overwrite=overwrite, names=[name])
    return result.rows, result.computed, result.static_bands


@contextlib.contextmanager
def _ray_session(address: str, workers: int | None):
    """Ray for the block: a local one ("local", ``workers`` CPUs) or a cluster's; one already
    running in this process is used as it is (and left running)."""
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs Ray: pip install 'roadscale[ray]'") from None
    started = not ray.is_initialized()
    if started:
        where = {"num_cpus": workers} if address == "local" else {"address": address}
        ray.init(**where, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _gather(ray, futures: list) -> list:
    """The tasks' results; a task's expected error (a ``RoadscaleError``) is raised as itself."""
    try:
        return ray.get(futures)
    except ray.exceptions.RayTaskError as exc:
        if isinstance(exc.cause, RoadscaleError):
            raise exc.cause from None
        raise


def run_on_ray(
    job: PredictJob,
    files: list[InputFile],
    out: str | Path,
    address: str = "local",
    *,
    resume: bool = False,
    overwrite: bool = False,
    workers: int | None = None,
    cpus_per_task: float = 1.0,
    say=lambda text: None,
) -> PredictOutputs:
    """Run ``job`` with one Ray task per input (module docstring); the merged rows.

    ``address``: "local" starts Ray on this machine (``workers`` CPUs, default all), anything
    else is a running cluster's address (``ray.init(address=...)``).
    """
    out = Path(out)
    names = input_names([f.path for f in files])
    gpus = 1 if job.stack.device == "cuda" else 0
    settings = job.settings()
    # The driver's folder obeys a plain run's rules (not empty: --overwrite or --resume, and only
    # a run's own outputs are replaced); its inputs' folders keep their own logs, so a failure
    # keeps what finished.
    top = RunFolder(
        out,
        "predict",
        {**settings, "distributed": "ray"},
        RAY_OUTPUTS,
        overwrite=overwrite,
        resume=resume,
        inputs=[f.path for f in files],
        remove_on_failure=False,
    )
    top.check()
    if not overwrite:  # every input's folder is checked before Ray starts (--overwrite replaces them)
        for name in names:
            RunFolder(out / "inputs" / name, "predict", settings, PREDICT_OUTPUTS, resume=resume).check()
    with _ray_session(address, workers) as ray, top:
        say(f"ray: {len(files)} inputs over {ray.cluster_resources().get('CPU', 0):g} CPUs")
        remote = ray.remote(num_cpus=cpus_per_task, num_gpus=gpus)(_task)
        results = _gather(
            ray,
            [
                remote.remote(job, file, str(out / "inputs" / name), name, resume, overwrite)
                for file, name in zip(files, names, strict=True)
            ],
        )
        rows = [row for task_rows, _, _ in results for row in task_rows]
        computed = sum(c for _, c, _ in results)
        static = {group: row for _, _, bands in results for group, row in bands.items()}
        write_tables(out, rows)
    return PredictOutputs(rows=rows, computed=computed, reused=len(rows) - computed, static_bands=static)


def _fill(job, indices):
    return fill_cache(job, indices)


def evaluate_on_ray(
    job, count: int, address: str = "local", *, workers: int | None = None, say=lambda t: None
) -> int:
    """Fill ``job``'s evaluation cache with one Ray task per share of the ``count`` frames.

    The shares are contiguous runs of the split (a worker's frames share drives, so its reads
    stay local); the command's ordinary pass over every frame then finds them all cached and
    builds the tables, the same tables a single process makes (the cache is keyed by content).
    Returns how many frames the workers evaluated.
    """
    with _ray_session(address, workers) as ray:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        shares = max(1, min(count, 4 * cpus))
        bounds = [round(k * count / shares) for k in range(shares + 1)]
        say(f"ray: {count} frames in {shares} shares over {cpus} CPUs")
        remote = ray.remote(num_cpus=1)(_fill)
        futures = [
            remote.remote(job, list(range(a, b))) for a, b in zip(bounds, bounds[1:], strict=False) if b > a
        ]
        return sum(_gather(ray, futures))
