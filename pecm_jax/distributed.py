"""Splitting a batch over devices and hosts, for :func:`pecm_jax.sweep.sweep`.

Several devices: with ``shard=True`` (default: when more than one device is visible) the batch axis
is split over a one-axis :class:`jax.sharding.Mesh` of all devices with a
:class:`jax.sharding.NamedSharding`; the jitted chunk runs where its data lives. The batch is
padded with copies of its last member up to a multiple of the device count; the copies are
dropped. Several hosts (processes): call :func:`init_distributed` (a thin wrapper of
``jax.distributed.initialize`` that also selects the CPU collectives) in every process, then call
:func:`pecm_jax.sweep.sweep` with the same members in every process, as JAX's multi-controller model expects.
``jax.devices()`` then lists every process's devices and the mesh spans them; each process
builds only its own shards of the inputs (``jax.make_array_from_callback``), the driver's
per-chunk decisions (overflow, done) read the whole batch through
``multihost_utils.process_allgather`` (:func:`pecm_jax.driver.fetch`) so that every process takes the same branch, and every
process gets every member's result. Tested on one machine with 4 host devices in one process
and with 2 processes × 2 devices (``tests/test_sweep.py``); ``pecm-jax order --coordinator``
runs the order sweep that way.
"""

from __future__ import annotations

import jax
import numpy as np

from .exceptions import InputError
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = ["init_distributed", "mesh_sharding", "put"]


def mesh_sharding(n_dev):
    """A sharding of a leading batch axis over the first ``n_dev`` devices (a one-axis mesh)."""
    mesh = Mesh(np.asarray(jax.devices()[:n_dev]), ("batch",))
    return NamedSharding(mesh, PartitionSpec("batch"))


def put(tree, sharding):
    """``tree`` (host or device arrays with a leading batch axis) as global arrays split by
    ``sharding``. Each process materialises only its addressable shards, so the same call serves
    one process (every shard local) and several (``jax.distributed``)."""
    def put(a):
        a = np.asarray(a)
        return jax.make_array_from_callback(a.shape, sharding, lambda idx: a[idx])
    return jax.tree_util.tree_map(put, tree)


def init_distributed(coordinator: str, num_processes: int, process_id: int, *,
                     local_devices: int | None = None) -> None:
    """Join a multi-process run (every process calls it, before any other JAX work).

    ``coordinator``: ``host:port`` of process 0; ``local_devices``: CPU devices per process (JAX's
    ``jax_num_cpu_devices``; only before JAX's backend starts). On the CPU the
    cross-process collectives (used to gather results) go through gloo."""
    if not (isinstance(num_processes, int) and num_processes >= 1):
        raise InputError(f"num_processes must be an integer >= 1, got {num_processes!r}")
    if not (isinstance(process_id, int) and 0 <= process_id < num_processes):
        raise InputError(f"process_id must be in [0, {num_processes}), got {process_id!r}")
    if ":" not in str(coordinator):
        raise InputError(f"coordinator must be 'host:port', got {coordinator!r}")
    if local_devices is not None:
        if isinstance(local_devices, bool) or not isinstance(local_devices, int) or local_devices < 1:
            raise InputError(f"local_devices must be an integer >= 1, got {local_devices!r}")
        jax.config.update("jax_num_cpu_devices", int(local_devices))
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=str(coordinator),
                               num_processes=num_processes, process_id=process_id)
