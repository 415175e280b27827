"""Where a batch's clips run: in this process one after another, or as Dask tasks on a cluster.

    open_engine(workers=N | scheduler="tcp://HOST:8786") -> context manager yielding a
        distributed.Client (None: serial)
    run_batch(jobs, *, client=None, convert=core.batch.tasks.convert_clip, progress=None) -> results

Dask (``dask[distributed]``, the ``cluster`` extra) is imported only here and only when a
cluster is asked for. Each clip is one task (core.batch.tasks.convert_clip); the scheduler places
tasks on free workers, and a task whose worker dies is rescheduled on another (the scheduler's
``distributed.scheduler.allowed-failures`` deaths per task, 3 by default, before it gives up
on that clip with KilledWorker); a task that raises an unexpected exception is retried
``RETRIES`` times. A clip's own failure (core.batch.tasks returns it as a result) is not retried.
"""

import contextlib
import logging
import os
import uuid

from . import tasks
from ..errors import VidmocapError

RETRIES = 1  # unexpected exceptions (a flaky shared folder): one more try, on any worker
CONNECT_TIMEOUT_S = 30


@contextlib.contextmanager
def open_engine(*, workers=None, scheduler=None):
    """Yield a Dask client: a local cluster of ``workers`` processes (one thread each, loopback
    only, no dashboard), or a connection to the scheduler at ``scheduler``; None for neither
    (serial). Raises VidmocapError when Dask is missing or the scheduler cannot be reached."""
    if not workers and not scheduler:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise VidmocapError("--workers and --scheduler need Dask: pip install -e \".[cluster]\" "
                            "(or pip install \"dask[distributed]\")") from None
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        else:
            # the scheduler's HTTP routes on a free port (8787 may be another cluster's); the
            # workers' log lines stay quiet (a clip's failure is reported in its result, and a
            # worker's complaints while the cluster shuts down after Ctrl-C are noise)
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None,
                                   scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                   silence_logs=logging.CRITICAL)
            client = Client(cluster)
        _share_cores_per_host(client)
    except (OSError, TimeoutError) as err:
        if cluster is not None:
            cluster.close()
        where = f"--scheduler {scheduler}" if scheduler else f"--workers {workers}"
        raise VidmocapError(f"{where}: cannot start or reach the cluster ({err})") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _share_cores(workers):
    """In a worker process, one of ``workers`` on its machine: OpenCV's threads at the machine's
    share of cores per worker, so the workers do not fight over the cores (OpenCV's default is
    every core in every process; a serial run keeps them all)."""
    import cv2

    cv2.setNumThreads(max(1, (os.cpu_count() or 1) // workers))


def _share_cores_per_host(client):
    """Give every worker its machine's share of cores (workers counted per host)."""
    hosts = {}
    for address, info in client.scheduler_info().get("workers", {}).items():
        hosts.setdefault(info.get("host", address), []).append(address)
    for addresses in hosts.values():
        client.run(_share_cores, len(addresses), workers=addresses)


def _call(convert, job):
    """The task: one clip (module level, so workers import it by name)."""
    return convert(**job)


def _reason(err):
    """One line for an exception that ended a task."""
    if type(err).__name__ == "KilledWorker":
        return "its worker died on every try (see distributed.scheduler.allowed-failures)"
    first = (str(err).strip().splitlines() or [""])[0]
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def run_batch(jobs, *, client=None, convert=None, progress=None):
    """Convert every job (core.batch.tasks.plan_jobs); returns their results (core.batch.tasks.convert_clip's
    dicts) in the jobs' order.

    client: a distributed.Client (open_engine), or None to run here, one clip after another;
    convert: the per-clip function (default core.batch.tasks.convert_clip; keyword arguments = a job);
    progress: callable(done, total, failed) after each clip.
    On KeyboardInterrupt the clips not yet finished are cancelled and it propagates: a clip is
    either complete (its outputs and manifest in place) or left as it was.
    """
    convert = convert or tasks.convert_clip
    results = [None] * len(jobs)
    failed = 0

    def finished(i, result):
        nonlocal failed
        results[i] = result
        failed += result["status"] == "failed"
        if progress is not None:
            progress(sum(r is not None for r in results), len(jobs), failed)

    if client is None:
        for i, job in enumerate(jobs):
            try:
                result = convert(**job)
            except Exception as err:  # noqa: BLE001 - one clip failing must not stop the rest
                result = tasks.failed_result(job["name"], _reason(err))
            finished(i, result)
        return results

    from distributed import as_completed

    run = uuid.uuid4().hex[:8]
    futures = {client.submit(_call, convert, job, key=f"vidmocap-{job['name']}-{run}",
                             retries=RETRIES, pure=False): i for i, job in enumerate(jobs)}
    try:
        for future in as_completed(futures):
            i = futures[future]
            try:
                result = future.result()
            except Exception as err:  # noqa: BLE001 - reported as that clip's failure
                result = tasks.failed_result(jobs[i]["name"], _reason(err))
            finished(i, result)
    except BaseException:
        client.cancel(list(futures))
        raise
    return results
