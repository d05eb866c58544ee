"""pp_bringup: graph files to node processes (launch, its check, process groups, warm
spares), the closed-loop demo, the graph harness and the `pp` command line."""
