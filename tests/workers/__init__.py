"""Tests of the worker package (the huey side of the jobs)."""
