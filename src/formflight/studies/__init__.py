"""Studies and benchmarks: many runs of the simulator or the planners, and their tables.

The controller comparison, landing sweep, reconfiguration flights and
benchmark, assignment scale benchmark and the speed bench. Independent runs
go through one process-pool runner, :func:`formflight.studies.pool.map_runs`.
``viz`` draws what these return; it never runs them.
"""
