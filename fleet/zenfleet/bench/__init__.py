"""The bench: run scenarios in-process, measure every agent, draw figures.

- :mod:`.runner` — :func:`~zenfleet.bench.runner.run_in_process`, the per-tick loop through the
  same codec and agent runtime as a distributed lockstep run, and :class:`RunResult`.
- :mod:`.metrics` — per-agent metrics of a run (success, clearance, path ratios, oscillation…).
- :mod:`.shortest` — grid A* on the inflated map (the shortest collision-free path).
- :mod:`.families` — seeded generators of the classic potential-field failure scenes.
- :mod:`.suites` — named suites of (scenario, seed) cases.
- :mod:`.plots` — trajectory figures and a metrics table (matplotlib, Agg).
- :mod:`.cli` — ``zenfleet bench``.
"""
