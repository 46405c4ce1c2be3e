"""Starting Ray for the jobs that use it (``forcetrack sweep``, ``evaluate --backend ray``).

One home for the worker environment and the two ways to start: join a running cluster at
``address``, or start a local Ray of our own. Local mode passes ``address="local"``: without it,
a stale ``/tmp/ray/ray_current_cluster`` left by any earlier ``ray start`` makes ``ray.init`` try
to join that (possibly dead) cluster instead.
"""

from __future__ import annotations

import logging
import os
import socket

# How long a cluster's address may take to answer before the job gives up (Ray itself retries
# for minutes).
CONNECT_TIMEOUT_S = 10.0

# Each trial or task runs one single-threaded job per CPU Ray gives it: numba's and OpenMP's
# spinning worker threads would only fight over the cores.
TRIAL_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE", "OMP_NUM_THREADS": "1"}


def worker_env() -> dict[str, str]:
    """The environment variables every Ray worker gets: ``TRIAL_ENV`` and our ``PYTHONPATH``."""
    env_vars = dict(TRIAL_ENV)
    if os.environ.get("PYTHONPATH"):  # a source checkout on the path: the trials use it too
        env_vars["PYTHONPATH"] = os.environ["PYTHONPATH"]
    return env_vars


def init_ray(address: str | None = None, num_cpus: int | None = None) -> None:
    """Join the cluster at ``address``, or start a local Ray on ``num_cpus`` (default: all)."""
    import ray

    # Ray's INFO lines and the workers' own (coloured) output stay in Ray's logs: a job prints
    # its progress and its one-line errors itself.
    quiet = {"runtime_env": {"env_vars": worker_env()}, "log_to_driver": False,
             "logging_level": logging.WARNING}  # fmt: skip
    if address:
        check_address(address)
        ray.init(address=address, **quiet)
    else:
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                 **quiet)  # fmt: skip


def check_address(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """``ValueError`` naming ``address`` unless something listens there (``host:port`` or
    ``ray://host:port``; ``auto`` is left to Ray)."""
    if address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--address must be HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise ValueError(f"--address {address}: no Ray cluster answers there ({error})") from None
