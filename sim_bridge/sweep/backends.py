"""Where runs execute: local worker processes (default) or Ray tasks; both call sweep.run.execute.

A backend offers `slots` runs at a time, `submit(task) -> handle`, `wait(handles, timeout) -> finished`,
`result(handle) -> record` and `cancel(handles)` (stop runs now: an interrupted sweep leaves no run writing
into a folder that its resume empties); the scheduler (sweep.scheduler) keeps its slots busy. Ray is an
optional extra (`pip install .[ray]`): imported only when asked for.
"""
import multiprocessing
import os
from concurrent import futures

from sim_bridge.sweep.run import execute


class LocalBackend:
    """`workers` processes of this machine (spawned: a fresh interpreter each, no forked torch or DDS state)."""

    name = "local"

    def __init__(self, workers: int = 2):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.slots = workers
        self.pool = None

    def __enter__(self):
        self.pool = futures.ProcessPoolExecutor(self.slots, mp_context=multiprocessing.get_context("spawn"))
        return self

    def __exit__(self, *exc):
        self.pool.shutdown(wait=True, cancel_futures=True)
        return False

    def cancel(self, handles: list) -> None:
        for handle in handles:
            handle.cancel()
        # A running future cannot be cancelled: end its worker (Python 3.14 has pool.terminate_workers()).
        for process in list(getattr(self.pool, "_processes", {}).values()):
            process.terminate()

    def submit(self, task: dict):
        return self.pool.submit(execute, task)

    def wait(self, handles: list, timeout: float) -> list:
        done, _ = futures.wait(handles, timeout=timeout, return_when=futures.FIRST_COMPLETED)
        return list(done)

    def result(self, handle) -> dict:
        return handle.result()


class RayBackend:
    """One Ray task per run (num_cpus=1): a local Ray started here, or the cluster at `address`.

    On a cluster the runs' crash logs and checkpoints stay on the node that ran them (the same path there);
    the record each task returns holds every number the statistics use.
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        self.workers, self.address = workers, address
        self.slots = workers or 1

    def __enter__(self):
        try:
            import ray
        except ImportError:
            raise RuntimeError("the Ray backend needs ray: pip install '.[ray]' (or pip install ray)") from None
        self.ray = ray
        if self.address:
            ray.init(address=self.address, log_to_driver=False)
        else:
            ray.init(num_cpus=self.workers or os.cpu_count(), include_dashboard=False, log_to_driver=False)
        self.slots = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.remote = ray.remote(num_cpus=1, max_retries=0)(execute)
        return self

    def __exit__(self, *exc):
        self.ray.shutdown()  # a cluster at --address keeps running; this only disconnects
        return False

    def cancel(self, handles: list) -> None:
        for handle in handles:
            self.ray.cancel(handle, force=True)

    def submit(self, task: dict):
        return self.remote.remote(task)

    def wait(self, handles: list, timeout: float) -> list:
        ready, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        return ready

    def result(self, handle) -> dict:
        return self.ray.get(handle)


def make_backend(name: str, workers: int | None, address: str | None = None):
    if name == "local":
        return LocalBackend(workers or 2)
    if name == "ray":
        return RayBackend(workers, address)
    raise ValueError(f"unknown backend {name!r}: local or ray")
