"""The job kinds the API accepts are those the workers can run."""

from __future__ import annotations

from typing import get_args

import pytest

from service.jobs.schemas import JobKind
from workers import kinds


def test_every_kind_of_the_api_has_a_handler_and_no_other() -> None:
    assert set(get_args(JobKind)) == set(kinds.HANDLERS)
    for name in kinds.HANDLERS:
        assert callable(kinds.handler(name))
    with pytest.raises(ValueError, match="unknown job kind 'nothing'; known: dataset"):
        kinds.handler("nothing")
