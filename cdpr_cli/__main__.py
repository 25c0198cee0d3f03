"""``python -m service.cli``: the ``cdpr-sag`` command."""

from service.cli import app

app()
