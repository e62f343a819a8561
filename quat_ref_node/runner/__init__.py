"""
The Monte Carlo campaign engine: runs distributed with Dask, results stored by run key.

:mod:`.engine` runs :class:`~quat_ref_node.core.campaign.runs.RunSpec` s on a Dask cluster (a local
one by default, or any scheduler) or, without Dask, on a process pool with the same results;
:mod:`.store` keeps one file per run and writes the tables (the plot is drawn by
:mod:`quat_ref_node.formats.figures`). Dask and pyarrow are imported only when a campaign runs.
"""

#: Seconds to reach a Dask scheduler and read its handshake: the default and the largest.
CONNECT_TIMEOUT = 5.0
MAX_CONNECT_TIMEOUT = 600.0
#: At most this many ticks to compute, ``auto`` takes the process pool though Dask is
#: installed: 0.3 s of one worker's time, where a local Dask cluster's start (1.5 s longer
#: than the pool's) would be most of the wait.
SMALL_CAMPAIGN_TICKS = 100_000
