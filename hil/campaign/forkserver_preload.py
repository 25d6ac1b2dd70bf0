"""Imported once by the forkserver the embedded cluster's workers fork from
(hil.campaign.cluster.start_forkserver): what every run needs, loaded before any worker exists,
so that each worker starts with it instead of importing the bench and loading the compiled
kernels from numba's cache on its own (~0.8 s of CPU per worker, every cluster and every
restart of a stuck worker). Importing this module is the loading; it defines nothing."""

from __future__ import annotations

import hil.runner  # noqa: F401 -- Bench, run_inproc and all they import
from hil import config as C
from hil.campaign import case  # noqa: F401 -- run_case, the task
from hil.kernel import warm_up

C.load_vehicle(), C.load_controllers()
warm_up()
