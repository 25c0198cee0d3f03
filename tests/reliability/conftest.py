"""The reliability tests use the service tests' fixtures (apps, database, teams)."""

from tests.service.conftest import *  # noqa: F403
