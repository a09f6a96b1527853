"""Rendering past one machine: pixel batches as tasks on a Dask distributed cluster.

The client makes what every worker shares once, on its own device (pipeline.render.prepare_render: the
VPLs, the G-buffer, the method's host structure) and broadcasts it to the workers once
(`Client.scatter(..., broadcast=True)`), less the G-buffer, which each worker traces again (one
camera ray per pixel, the same rays); each task shades one batch of pixel groups (the
batches a one-process render launches) on the worker's render.DeviceShading, the same code a
one-process render runs, and returns those pixels with their diagnostic rows. Each worker
process opens its OpenCL device once (WSPD_CL_DEVICE on that worker, else its default) and
keeps the kernels and the device arrays of a render across its tasks. A worker lost mid-render
has its tasks run again elsewhere by the scheduler, and the job is sent again if the lost worker
held its only copy. Needs the `dask` extra (`pip install 'wspd-cl[dask]'`).

Scheduler specs: `tcp://HOST:PORT` (a running `dask scheduler`, with `dask worker` processes)
or `local:N` (a LocalCluster of N worker processes on this machine, one thread each)."""
from __future__ import annotations

import contextlib
import os
import pickle
import threading
import time
import uuid
from dataclasses import dataclass, replace

import numpy as np

from ..base.errors import UserError
from .render import (DeviceShading, PreparedRender, RenderResult, ShadedPixels, assemble,
                     prepare_render)

DEFAULT_TIMEOUT = 30.0        # seconds to reach the scheduler, and for a first worker to join
KILL_HOOK = "WSPD_CL_TEST_EXIT_ON_FIRST_TASK"   # tests: the first worker to claim this file exits
JOB_SENDS = 3                 # times the shared job is sent before lost copies are an error


def require_distributed():
    try:
        import distributed
    except ImportError:
        raise UserError("--scheduler needs Dask distributed: pip install 'wspd-cl[dask]'") from None
    return distributed


@dataclass
class RenderJob:
    """What every worker shades from, sent once: key names the render (a worker keeps its
    device state per key); prep: the PreparedRender as shipped() leaves it (the packed scene,
    the VPLs, the method and its host structure): each worker traces the G-buffer itself, one
    camera ray per pixel, as the client did, and builds from it what is local to its tasks."""
    key: str
    prep: PreparedRender


@dataclass
class TaskResult:
    """A task's answer: the shaded pixels (with their counts, diagnostic rows and where they
    ran) and where it ran."""
    part: ShadedPixels
    worker: str
    nbytes: int = 0


class WorkerState:
    """One per worker process: its Device (opened on first use) and the DeviceShading of the
    render it is working on. A worker running tasks in several threads makes them one at a
    time (`lock`): a launch's per-group rows live in arrays of one launch."""
    current: "WorkerState | None" = None
    lock = threading.Lock()

    def __init__(self):
        from ..device.opencl import Device, select_device
        self.device = Device.open(select_device(None))
        self.jobs: dict[str, DeviceShading] = {}

    @classmethod
    def get(cls) -> "WorkerState":
        if cls.current is None:
            cls.current = cls()
        return cls.current

    def shading(self, job: RenderJob, worker: str) -> DeviceShading:
        """This worker's side of job, made on its first task here."""
        if job.key not in self.jobs:
            where = f"{self.device.name} at {worker}"
            self.jobs = {job.key: DeviceShading(self.device, job.prep, where=where)}  # one at a time
        return self.jobs[job.key]


def shipped(prep: PreparedRender) -> PreparedRender:
    """What a worker needs of prep: the packed scene (uploaded there as it is, never packed
    again), no scene or BVH (what the packed scene was made of), no G-buffer (it traces its
    own), no statistics, and the method's structure without its host tree (the kernels read
    its arrays; the tree's node ids only name what the client reads in the diagnostics)."""
    return replace(prep, scene=None, bvh=None, gbuf=None, stats={},
                   structure=replace(prep.structure, tree=None))


def shade_batch(job: RenderJob, offset: int, count: int) -> TaskResult:
    """The task: groups [offset, offset + count) of job shaded on this worker's device. Errors
    name the worker and its device in one line."""
    import pyopencl as cl

    from distributed import get_worker

    from ..device.opencl import opencl_error
    worker = get_worker().address
    _test_exit_hook()
    try:
        with WorkerState.lock:
            try:
                state = WorkerState.get()
                part = state.shading(job, worker).shade(offset, count)
            except cl.Error as exc:
                where = WorkerState.current.device.name if WorkerState.current else "its device"
                raise opencl_error(where, exc) from None
    except UserError as exc:
        raise UserError(f"worker {worker}: {exc}") from None
    result = TaskResult(part, worker)
    result.nbytes = len(pickle.dumps(part, protocol=pickle.HIGHEST_PROTOCOL))
    return result


def _test_exit_hook() -> None:
    """For the fault test: with $WSPD_CL_TEST_EXIT_ON_FIRST_TASK naming a file, the first
    worker process to create it exits at once, holding its task."""
    path = os.environ.get(KILL_HOOK)
    if path:
        try:
            os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return
        os._exit(1)


@contextlib.contextmanager
def connect(spec: str, timeout: float = DEFAULT_TIMEOUT):
    """A Client of the scheduler spec (tcp://HOST:PORT or local:N) with at least one worker,
    closed (and a local cluster shut down) on exit. UserError when the scheduler cannot be
    reached or no worker joins within timeout seconds."""
    distributed = require_distributed()
    import logging
    logging.getLogger("distributed").setLevel(logging.ERROR)
    with contextlib.ExitStack() as stack:
        if spec.startswith("local:"):
            try:
                n = int(spec.split(":", 1)[1])
            except ValueError:
                n = 0
            if n < 1:
                raise UserError(f"--scheduler {spec}: local:N needs N >= 1 worker processes")
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                silence_logs=logging.CRITICAL))      # errors reach the user through the client
            address = cluster.scheduler_address
        elif "://" in spec:
            address = spec
        else:
            raise UserError(f"--scheduler {spec}: use tcp://HOST:PORT or local:N")
        try:
            client = stack.enter_context(distributed.Client(address, timeout=timeout))
        except (OSError, TimeoutError) as exc:
            raise UserError(f"--scheduler {spec}: cannot reach the scheduler "
                            f"({' '.join(str(exc).split())[:160]})") from None
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            raise UserError(f"--scheduler {spec}: no worker joined within {timeout:g} s "
                            "(start some with `dask worker ADDRESS`)") from None
        yield client


def render_distributed(scene, client, device, method, settings, *, vpls=None, bvh=None,
                       packed=None, structure=None, batch: int | None = None,
                       progress: bool = False) -> RenderResult:
    """Render scene with method at settings (base/settings.py) on the workers of client:
    prepared on device (the client's),
    the batches shaded as tasks. batch: groups per task (default: as a one-process render on
    as many devices as there are workers sizes them). The image and the diagnostics equal a
    one-process render of the same VPL set on the workers' device type. stats gain
    "distributed": workers, tasks, bytes sent to each worker, times the job was sent (again
    after a worker lost it), bytes per task answer."""
    from concurrent.futures import CancelledError

    from distributed import as_completed
    from ..base.progress import progress_bar

    workers = len(client.scheduler_info()["workers"])
    prep, _ = prepare_render(scene, [device], method, settings, vpls=vpls, bvh=bvh,
                             packed=packed, structure=structure,
                             shading_devices=max(2, workers))
    if batch is not None:
        prep.batch = max(1, int(batch))
    job = RenderJob(uuid.uuid4().hex, shipped(prep))
    job_bytes = len(pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL))
    t0 = time.perf_counter()
    tasks = prep.batches()
    pending = dict(enumerate(tasks))         # task index -> (offset, count), not yet shaded
    parts, answer_bytes, scatter_s, sends = [], [], 0.0, 0
    with progress_bar(total=len(tasks), unit="tile", disable=not progress, leave=False,
              desc=f"{method.name} on {workers} worker{'s' * (workers != 1)}") as bar:
        while pending:
            # Dask keeps a scattered value only where it is held: a worker lost while it holds
            # the only copy (its Active Memory Manager drops the broadcast's extra copies once
            # no waiting task needs them) takes the job with it, and the tasks waiting on it
            # are cancelled. The job is then sent again for the tasks not yet shaded.
            if sends == JOB_SENDS:
                times = f"{sends} time{'s' * (sends != 1)}"
                raise UserError(f"--scheduler: the workers lost the render's shared data {times} "
                                f"({len(pending)} of {len(tasks)} tasks unshaded); are workers "
                                "being restarted?")
            t1 = time.perf_counter()
            if sends:
                try:
                    client.wait_for_workers(1, timeout=DEFAULT_TIMEOUT)
                except (TimeoutError, OSError):
                    raise UserError(f"--scheduler: no worker left to send the render's shared "
                                    f"data to again within {DEFAULT_TIMEOUT:g} s "
                                    f"({len(pending)} of {len(tasks)} tasks unshaded)") from None
            shared = client.scatter(job, broadcast=True, hash=False)
            scatter_s += time.perf_counter() - t1
            sends += 1
            futures = {client.submit(shade_batch, shared, offset, count, pure=False): index
                       for index, (offset, count) in pending.items()}
            try:
                for future in as_completed(futures):
                    try:
                        r = future.result()
                    except CancelledError:
                        continue                 # its job was lost: sent again next round
                    del pending[futures[future]]
                    parts.append(r.part)
                    answer_bytes.append(r.nbytes)
                    bar.update(1)
            finally:
                client.cancel(list(futures) + [shared])
    prep.stats["render_s"] = time.perf_counter() - t0
    result = assemble(prep, parts)
    result.stats["distributed"] = {
        "workers": workers, "tasks": len(tasks), "groups_per_task": prep.batch,
        "bytes_to_each_worker": job_bytes, "scatter_s": scatter_s, "job_sends": sends,
        "bytes_per_task_mean": float(np.mean(answer_bytes)) if answer_bytes else 0.0,
        "bytes_answers_total": int(sum(answer_bytes))}
    return result
