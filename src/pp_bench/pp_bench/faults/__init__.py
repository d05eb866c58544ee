"""Signals and killed nodes in a running graph: one marked run (`runs`), the signal and
fault runs (`inject`), the fault cases (`cases`) and what they measure (`measure`)."""
