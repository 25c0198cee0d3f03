"""Forward kinematics kernels (placeholder until compiled)."""

from __future__ import annotations


def warm() -> None:
    """Nothing to compile yet."""
