"""pp_bench: the benchmarks (`pp bench`), the evaluation (`pp eval-predict`), the load run,
the fuzz and fault tooling, the bad-command-line cases and the layer rules. Not needed on a
robot; no package imports it."""
