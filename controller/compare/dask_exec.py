"""``redctl compare --executor dask``: the work units as Dask tasks.

The units are those of ``--jobs`` (:func:`controller.compare.runner.units_of`: one per
(scenario, method) for ``oneshot`` and ``trajectory`` scenarios, one per chunk of ``chunk:``
problems for ``random`` ones) and every task runs the same
:func:`~controller.compare.runner.run_unit`; the client gathers the outputs as they complete
(:func:`distributed.as_completed`), releases each one's future once it is read, and merges and
writes them with the same code as ``--jobs``. Problem ``i`` of a random suite is seeded by
``(seed, i)``, so the rows do not depend on the chunking nor on which worker ran what.

Without a scheduler address a :class:`distributed.LocalCluster` of ``workers`` single-threaded
worker processes is started (and closed); with one, the client connects to a running
``dask scheduler`` whose ``dask worker`` processes can import ``controller`` (the same redctl
version) and read the scenarios' config files at the same paths (docs/compare.md).

``dask[distributed]`` is optional (``pip install 'redctl[dask]'``); it is imported only here.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from controller.compare.random_suite import optional_module
from controller.compare.runner import Finished, Unit, run_unit
from controller.errors import RedctlError

#: seconds the client waits for a scheduler address to answer
CONNECT_TIMEOUT_S = 3.0


class SchedulerUnreachableError(RedctlError):
    """The Dask scheduler at an address did not answer within the timeout.

    Attributes:
        address: the scheduler address that was tried.
    """

    def __init__(self, address: str, timeout: float, reason: str) -> None:
        self.address = address
        super().__init__(f"no Dask scheduler answered at {address!r} within {timeout:g} s "
                         f"({reason}); start one with `dask scheduler` and workers with "
                         f"`dask worker {address}` (docs/compare.md)")


def _distributed() -> Any:
    return optional_module("distributed", package="dask[distributed]", feature="--executor dask")


class DaskExecutor:
    """Submits every unit to a Dask client and yields them as they complete.

    Args:
        client: a connected :class:`distributed.Client`.
    """

    def __init__(self, client: Any) -> None:
        self.client = client

    def run(self, units: Sequence[tuple[Any, Unit]]) -> Iterator[Finished]:
        """Yield ``(key, unit, result call)`` per unit, in completion order.

        The result call returns the unit's output or raises the error the task raised in its
        worker (or ``KilledWorker`` when its worker died); the future is released once read.
        """
        distributed = _distributed()
        tag = uuid.uuid4().hex[:8]
        pending: dict[str, tuple[Any, Unit]] = {}
        futures = []
        for n, (key, unit) in enumerate(units):
            fut = self.client.submit(run_unit, unit, key=f"redctl-{tag}-{n} {unit.label}", pure=False)
            pending[fut.key] = (key, unit)
            futures.append(fut)
        done = distributed.as_completed(futures, loop=self.client.loop)
        del futures
        for fut in done:
            key, unit = pending.pop(fut.key)
            yield key, unit, fut.result
            fut.release()


@contextmanager
def dask_executor(scheduler: str | None = None, *, workers: int = 2, processes: bool = True,
                  timeout: float = CONNECT_TIMEOUT_S) -> Iterator[DaskExecutor]:
    """A :class:`DaskExecutor` on a scheduler address, or on a LocalCluster it starts and stops.

    Args:
        scheduler: address of a running scheduler (``tcp://host:8786``), or None for a
            LocalCluster.
        workers: LocalCluster workers, one thread each.
        processes: LocalCluster workers in processes (False: threads of this process; tests).
        timeout: [s] to wait for the scheduler to answer.

    Raises:
        SchedulerUnreachableError: ``scheduler`` did not answer within ``timeout``.
        MissingDependencyError: ``dask[distributed]`` is not installed.
    """
    distributed = _distributed()
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerUnreachableError(scheduler, timeout, f"{type(exc).__name__}: {exc}") from None
        try:
            yield DaskExecutor(client)
        finally:
            client.close()
        return
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    try:
        client = distributed.Client(cluster, set_as_default=False)
        try:
            yield DaskExecutor(client)
        finally:
            client.close()
    finally:
        cluster.close()
