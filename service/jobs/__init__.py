"""Background jobs: the ``jobs`` table as the source of truth, the queue as a hint."""
