"""The web dashboard: one page at ``/`` and its static assets, using only the public API."""
