"""The wrench-feasible workspace of a stored robot over HTTP (seed Fig. 3)."""
