"""Imported once by the forkserver the embedded cluster's workers fork from
(hil.campaign.cluster.start_forkserver): what every run needs, loaded before any worker exists,
so that each worker starts with it instead of importing the bench and loading the compiled
kernels from numba's cache on its own (~0.8 s of CPU per worker, every cluster and every
restart of a stuck worker). Importing this module is the loading; it defines nothing.

An error here must not end the forkserver: every worker would then fail to start with Dask's
"Nanny failed to start" and no word of the cause. So it is kept, and the workers start without
the loading; each worker's warm-up (hil.campaign.cluster._warm, run by open_cluster on every
worker) loads the same configs and kernels and raises the same error to the client, which
reports it as any other (a bad configs/vehicle.toml is one `error:` line naming file and key)."""

from __future__ import annotations

from drivers.startup import loading

try:
    with loading():  # the cyclic collector paused, then what was loaded frozen for every fork
        from hil.campaign.cluster import load_for_runs

        load_for_runs()
except Exception:  # noqa: BLE001, S110 -- raised again, to the client, by each worker's _warm (above)
    pass
