"""Running and reporting: the evaluation harness, its statistics, its files and the command.

- :mod:`policies.lab.evaluate`: paired-seed episodes of several policies, streamed through a
  bounded window of worker processes, and their per-policy statistics.
- :mod:`policies.lab.stats`: means and 95% confidence intervals without SciPy.
- :mod:`policies.lab.scenario`: scenario files (TOML) read into a validated ``RestaurantConfig``.
- :mod:`policies.lab.specs`: policy specs, ``name[:key=value...]``, as the command line gives them.
- :mod:`policies.lab.report`: results.json (with its schema), the CSV rows, the table, the plot.
- :mod:`policies.lab.outputs`: atomic writes, the output folder's lock, stale-file removal.
- :mod:`policies.lab.cli`: the ``restaurant-marl`` command.

``import policies`` does not import this subpackage; it imports :mod:`policies`, never the reverse.
"""
