"""Compatibility import: the ORM tables moved to :mod:`service.db.tables` (issue 14; the
registry of trained models is ``service.models``).

Kept only for ``service/datasets/jobs.py``, which another branch is changing at the same time;
delete it once nothing imports ``service.db.models``.
"""

from service.db.tables import Dataset, DatasetChunk, RobotRevision

__all__ = ["Dataset", "DatasetChunk", "RobotRevision"]
