"""``python -m cdpr_cli``: the ``cdpr-sag`` command."""

from cdpr_cli import app

app()
