"""Tools over finished runs and evaluations: paired success tests, success against transitions,
learning curves, bit-identity of two runs, DAgger curves. Each runs as
`python -m warp_nutbolt.analysis.NAME --help`."""
