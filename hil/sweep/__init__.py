"""Studies at scale: a study file's points (hil.sweep.study) run in-process or on Dask
(hil.sweep.runner), cached by the hash of their inputs, into one table (hil.sweep.table)."""
