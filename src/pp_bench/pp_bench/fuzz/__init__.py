"""Fuzzed input: bad messages for every subscription (`messages`) and a fuzz run per node
(`nodes`)."""
