"""Demonstration datasets: recording teacher episodes, the zarr store, labels and plots.

`layout` names the arrays and attributes (the contract with training); `streams` holds an
episode in memory; `store` writes, checks and reads a store; `recorder` records an episode in
Drake, with `metadata` and `provenance` for its attributes; `collect` runs many in parallel;
`labelling` adds the compliance labels; `info` and `plots` show what is there.
"""
