"""ANFIS: first-order Sugeno adaptive neuro-fuzzy inference (Jang 1993) for sag surrogates.

``ANFIS`` is a scikit-learn style estimator trained by Jang's hybrid rule, Levenberg–Marquardt
or back-propagation, k outputs at once; ``metrics`` holds the error measures of the benchmarks;
``fis`` reads and writes MATLAB ``.fis`` files; ``datasets`` builds Jang's 1993 benchmarks;
``targets`` holds what a sag surrogate's rule base may learn instead of the sag (ln H per
cable, turned into sag by the catenary: :class:`~cdpr.anfis.targets.HorizontalForce`).

Example (the seed paper's four parallel models, trained together)::

    from cdpr.anfis import ANFIS

    model = ANFIS(mfs_per_input=3, mf_type="gauss", method="hybrid", epochs=100)
    model.fit(points, sag, X_check=check_points, y_check=check_sag)  # sag: (n, 4)
    model.predict(poses)  # (m, 4)
    model.history_.check_rmse  # (epochs, 4)
    write_fis(model, "out/")  # out/anfis_out1.fis ... anfis_out4.fis
"""

from cdpr.anfis.fis import read_fis, write_fis
from cdpr.anfis.membership import MF_TYPES, gauss2mf, gaussmf, gbellmf
from cdpr.anfis.model import ANFIS, INITS, METHODS
from cdpr.anfis.training import TrainingHistory

__all__ = [
    "ANFIS",
    "INITS",
    "METHODS",
    "MF_TYPES",
    "TrainingHistory",
    "gauss2mf",
    "gaussmf",
    "gbellmf",
    "read_fis",
    "write_fis",
]
