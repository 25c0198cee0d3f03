"""`cdpr-sag` with a fake stuck solver: every HiGHS QP call blocks forever, checkpoints and
time limits ignored (as the QP that cycled did before issue 23). Run as
``python -m tests.reliability.stuck_serve serve …``; the worker it starts is the real one."""

from __future__ import annotations

import threading

from cdpr.bounded import per_pose
from cdpr_cli import app


def _stuck(_qp: object) -> None:
    threading.Event().wait()  # never returns


per_pose._highs_qp = _stuck  # type: ignore[assignment]

if __name__ == "__main__":
    app()
