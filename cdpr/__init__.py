"""CDPR-Sag numerical core: tension distribution, Irvine catenary, sag-aware inverse kinematics,
workspace sampling, ANFIS surrogates and trajectories. Pure numpy/scipy; no web imports."""

from cdpr.robot import Cable, Robot

__all__ = ["Cable", "Robot"]
__version__ = "0.1.0"
