"""Fleet-scale runs on Dask (``dask.distributed``, the ``fleet`` extra): a cluster client
and the precomputation of many parameter sets x speed grids as independent tasks.

Each task computes one (parameter set, speed grid, speed) and writes its cache file with
the cache's atomic write, so workers that share a cache directory (a local disk, or NFS
and the like on a real cluster) never corrupt it, and a rerun computes only what is
missing. Nothing else of ridepsd imports Dask.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ridepsd.model.params import load_parameters
from ridepsd.online.predictor import Predictor, PredictorConfig, precompute_speed, speed_grid_kmh

__all__ = ["ParamSetTask", "dask_client", "param_set_tasks", "precompute_param_sets"]


def _distributed():
    try:
        import distributed
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("fleet runs need Dask: pip install 'ridepsd[fleet]'") from error
    return distributed


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A ``distributed.Client``: on the scheduler at ``scheduler`` (``tcp://host:8786``)
    if given, else on a local cluster of ``workers`` single-threaded worker processes
    (default: one per core) listening on 127.0.0.1 only, without a dashboard."""
    distributed = _distributed()
    if scheduler:
        client = distributed.Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    cluster = distributed.LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.WARNING,
    )
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@dataclass(frozen=True)
class ParamSetTask:
    """One speed of one parameter file and speed grid still missing from the cache."""

    params_file: str
    speeds: str
    speed_kmh: float


def param_set_tasks(
    params_files: list[Path], speed_grids: list[str], config: PredictorConfig, cache_dir
) -> list[tuple[ParamSetTask, tuple]]:
    """(task, arguments of :func:`ridepsd.online.predictor.precompute_speed`) of every speed not
    yet cached, over all parameter files x speed grids. Raises ParameterError for a bad
    file and ValueError for a bad grid before anything runs."""
    tasks = []
    for path in params_files:
        params = load_parameters(path)
        for grid in speed_grids:
            grid_config = dataclasses.replace(config, speeds_kmh=speed_grid_kmh(grid))
            predictor = Predictor(params, grid_config, cache_dir=cache_dir)
            for kmh in predictor.missing_speeds_kmh():
                arguments = (params, grid_config, kmh, str(predictor.cache.directory))
                tasks.append((ParamSetTask(str(path), grid, kmh), arguments))
    return tasks


def precompute_param_sets(
    client,
    params_files: list[Path],
    speed_grids: list[str],
    config: PredictorConfig,
    cache_dir,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Fill the cache for every parameter file x speed grid on ``client``'s workers.

    Returns ``{"computed": n, "failed": [(file, grid, speed, error), ...]}``; a failed
    speed does not stop the others (rerun to retry it).
    """
    distributed = _distributed()
    tasks = param_set_tasks(params_files, speed_grids, config, cache_dir)
    futures = {
        client.submit(precompute_speed, *arguments, pure=False): task for task, arguments in tasks
    }
    done, failed = 0, []
    for future in distributed.as_completed(futures):
        task = futures[future]
        try:
            future.result()
        except Exception as error:  # reported per task, the others go on
            failed.append((task.params_file, task.speeds, task.speed_kmh, repr(error)))
        done += 1
        if progress is not None:
            progress(done, len(futures))
    return {"computed": len(futures) - len(failed), "failed": failed}
