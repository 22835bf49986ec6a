"""hexa's benchmarks: commands with goals, run from the repository (``make bench``).

Not shipped in any package: each module is ``python -m bench.<name>`` from the repository root
(docs/performance.md has the figures and the commands). Shared helpers are in :mod:`bench.common`.
"""
