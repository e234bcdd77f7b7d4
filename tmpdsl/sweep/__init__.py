"""`tmpc sweep`: one compile per point of a grid of param values, on Dask (docs/sweep.md).

params.py (-D values -> axes -> points), point.py (one point on a worker -> a record),
store.py (records -> .jsonl/.json/.csv/.parquet), run.py (the Dask client: `run_sweep`),
plot.py (records -> a realizability map), arguments.py and command.py (the command line).
Nothing here imports Dask at import time: only `run.py`'s functions do, when they run.
"""
