"""A dask.distributed scheduler for the campaigns and studies: connect after checking it is one, and gather
results as they complete, saying a lost scheduler or a failed cluster in one line (BackendLostError, exit 4).
"""
from __future__ import annotations

import asyncio
from collections.abc import Callable

from legvision.models.errors import BackendLostError, ConfigError


async def scheduler_identity(address: str, timeout_s: float) -> dict:
    """The scheduler's answer to Dask's `identity` request (its type and workers)."""
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout_s)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def scheduler_answers(address: str, timeout_s: float = 1.0) -> bool:
    """Whether a Dask scheduler answers at `address` within `timeout_s`."""
    try:
        identity = asyncio.run(asyncio.wait_for(scheduler_identity(address, timeout_s), timeout_s))
    except Exception:  # noqa: BLE001 - any failure to answer means no scheduler there
        return False
    return isinstance(identity, dict) and identity.get("type") == "Scheduler"


def _quiet_distributed_logs() -> None:
    """distributed logs a lost scheduler as tracebacks; the caller says it in one line itself."""
    import logging

    names = [n for n in logging.root.manager.loggerDict if n == "distributed" or n.startswith("distributed.")]
    for name in names:
        logger = logging.getLogger(name)
        logger.setLevel(logging.CRITICAL)
        for handler in logger.handlers:
            handler.setLevel(logging.CRITICAL)


def connect_dask(address: str, timeout_s: float = 5.0):
    """A Client of the scheduler at `address`, after checking within `timeout_s` that it is one.

    distributed.Client waits forever on a server that accepts the connection but does not speak
    Dask's protocol (an HTTP port, for instance), whatever its timeout: ask the scheduler for its
    identity first, under a hard asyncio timeout.
    """
    from distributed import Client

    try:
        identity = asyncio.run(asyncio.wait_for(scheduler_identity(address, timeout_s), timeout_s))
    except TimeoutError:
        raise ConfigError(f"no Dask scheduler answered at {address!r} within {timeout_s:g} s "
                          "(--dask-timeout; is it a scheduler's address, e.g. tcp://host:8786?)") from None
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    if not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        kind = identity.get("type") if isinstance(identity, dict) else None
        raise ConfigError(f"{address!r} is not a Dask scheduler (it answers as {kind or 'something else'})")
    if not identity.get("workers"):
        raise ConfigError(f"the Dask scheduler at {address!r} has no workers")
    _quiet_distributed_logs()
    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None


def failure_message(client, address: str, exc: BaseException, kept: str) -> str:
    """One line for a Dask failure: a lost scheduler (the client's status, or no answer to `identity` within
    a second: the connection may close before the client notices) or another failure of the cluster."""
    lost = client.status != "running" or not scheduler_answers(address, 1.0)
    what = ("lost the Dask scheduler at " + address if lost
            else f"the Dask cluster at {address} failed ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
    return f"{what}; the {kept} written so far are kept: run the same command again to resume"


def gather_as_completed(client, address: str, futures: list, on_result: Callable, kept: str) -> None:
    """Call on_result(future, result) in completion order; a Dask failure is BackendLostError naming what
    is `kept` (already saved by on_result); any other exception cancels the futures left and propagates."""
    from distributed import as_completed
    from distributed.client import FutureCancelledError
    from distributed.comm import CommClosedError
    from distributed.scheduler import KilledWorker

    try:
        for fut in as_completed(futures):
            on_result(fut, fut.result())
    except (FutureCancelledError, CommClosedError, KilledWorker, OSError, TimeoutError) as exc:
        raise BackendLostError(failure_message(client, address, exc, kept)) from None
    except BaseException:
        client.cancel(futures)
        raise
