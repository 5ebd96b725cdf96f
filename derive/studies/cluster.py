"""Running a study's independent samples on a Dask cluster (``--scheduler ADDRESS``).

The studies that run many independent closed loops (``smcgen montecarlo``, the grid of
``smcgen sampled``) hand their work out in chunks of plain data (numbers, strings, frozen
dataclasses of floats): never a ctypes object or a path to a compiled program, since a worker
on another machine has neither.  Each task builds (or finds in its own cache) the simulation
program it needs with :func:`derive.sim.csim.build_sim_program`, so a worker needs smcgen
installed (the same version as the client: the task checks that it built the same program)
and a C compiler, nothing else.

``dask.distributed`` is the optional extra ``smcgen[dask]``; it is imported only here and
only when a scheduler is asked for.  Results come back in the order the chunks were cut,
whatever order the workers finish them in, so a study gives the same numbers on any number
of workers.
"""

from __future__ import annotations

import asyncio
import math
from typing import Any, Callable, Sequence

__all__ = ["ClusterError", "EXTRA_HINT", "connect", "run_chunks", "chunk_size"]

#: what a user without the extra is told
EXTRA_HINT = "--scheduler needs dask.distributed, the optional extra smcgen[dask] (pip install 'smcgen[dask]')"

#: seconds to wait for the scheduler before giving up
CONNECT_TIMEOUT = 5.0


class ClusterError(RuntimeError):
    """The extra is missing or the scheduler cannot be reached (a usage error: exit 2)."""


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ClusterError(EXTRA_HINT) from None
    return distributed


def connect(address: Any, timeout: float | None = None):
    """A ``dask.distributed.Client`` for ``address`` (a scheduler address such as
    ``tcp://host:8786``, or a Client, which is returned as is).

    Raises
    ------
    ClusterError
        When ``dask.distributed`` is not installed, or the scheduler cannot be reached within
        ``timeout`` seconds (default :data:`CONNECT_TIMEOUT`; the message names the address).
    """
    distributed = _distributed()
    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    if isinstance(address, distributed.Client):
        return address
    if not isinstance(address, str) or not address.strip():
        raise ClusterError(f"--scheduler: expected a scheduler address such as tcp://host:8786, got {address!r}")
    address = address.strip()
    try:
        # ask first, on a connection of our own, whether a Dask scheduler answers there: a Client
        # that fails half-way keeps retrying and complains again when it is collected
        who = asyncio.run(_identity(distributed, address, timeout))
        if not isinstance(who, dict) or who.get("type") != "Scheduler":
            raise ValueError("what answers there is not a Dask scheduler")
        return distributed.Client(address, timeout=timeout, set_as_default=False)
    except MemoryError:  # a length prefix read from something that is not Dask
        raise ClusterError(f"--scheduler {address}: what answers there does not speak Dask's protocol") from None
    except Exception as exc:  # OSError, TimeoutError, ValueError (unknown protocol), ...
        text = " ".join(str(exc).split()) or exc.__class__.__name__
        raise ClusterError(f"--scheduler {address}: cannot connect to a Dask scheduler: {text[:300]}") from None


async def _identity(distributed, address: str, timeout: float):
    comm = await distributed.comm.connect(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await asyncio.wait_for(comm.read(), timeout)
    finally:
        comm.abort()


def worker_threads(client) -> int:
    """The number of worker threads the cluster has now (at least 1)."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:
        return 1


def chunk_size(items: int, threads: int, min_chunks: int = 20) -> int:
    """Samples per task: about four tasks per worker thread (so that a slow worker does not
    hold up the end), never fewer than ``min_chunks`` tasks when there are that many samples.
    A task costs about a millisecond on the cluster; a closed-loop run of the paper's arm
    several, so chunks of a few samples already make the overhead small."""
    chunks = max(min_chunks, 4 * max(1, threads))
    return max(1, math.ceil(items / chunks))


def run_chunks(
    client, fn: Callable, chunks: Sequence[Sequence], *args, progress: Callable | None = None, total: int | None = None
) -> list:
    """``[fn(*args, chunk) for chunk in chunks]`` on the cluster, in the order of ``chunks``.

    ``progress(done, total)`` is called as chunks finish (``done`` counts items).
    """
    distributed = _distributed()
    total = sum(len(c) for c in chunks) if total is None else total
    futures = [client.submit(fn, *args, list(c), pure=False) for c in chunks]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(futures)
    done = 0
    try:
        for fut in distributed.as_completed(futures, loop=client.loop):
            i = index[fut.key]
            results[i] = fut.result()  # re-raises the task's exception (e.g. CEngineError) here
            done += len(chunks[i])
            if progress:
                progress(done, total)
    finally:
        client.cancel([f for f in futures if not f.done()])
    return results
