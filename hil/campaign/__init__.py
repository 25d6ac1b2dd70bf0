"""Campaigns: many runs (scenarios x controllers x truth profiles x seeds) as one test plan.

One Dask task per run (docs/campaigns.md):
    spec.py      the campaign TOML file, validated, expanded into cases
    case.py      one case run on a worker (inproc in the worker, lockstep as `run` processes)
    cluster.py   the Dask client: embedded LocalCluster on 127.0.0.1 or a scheduler by address
    journal.py   per-run journal (survives SIGKILL) compacted into results.parquet
    engine.py    submit, collect, resume; the one way the bench runs many runs
    verdict.py   per-case checks and the paper's findings per (plant, seed) group
    junit.py     junit.xml;  report.py  report.md with PNG plots
    perf.py      `perf --suite campaign`
"""
