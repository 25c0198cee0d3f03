"""Models: see routes.py, service.py and jobs.py."""
