"""The dashboard's training form shows the API's defaults, by value (issue 13: its epochs
default was 20 against the API's 10, and its selects said only "(default)")."""

from __future__ import annotations

import re
from importlib import resources

from service.models.schemas import AnfisSettings

PAGE = resources.files("service.dashboard").joinpath("static", "index.html").read_text()


def _input_value(element_id: str) -> str:
    tag = re.search(rf'<input id="{element_id}"[^>]*>', PAGE, flags=re.S)
    assert tag is not None, element_id
    value = re.search(r'value="([^"]*)"', tag.group(0))
    assert value is not None, element_id
    return value.group(1)


def _first_option(element_id: str) -> str:
    select = re.search(rf'<select id="{element_id}"[^>]*>(.*?)</select>', PAGE, flags=re.S)
    assert select is not None, element_id
    option = re.search(r"<option(?: value=\"([^\"]*)\")?>([^<]*)</option>", select.group(1))
    assert option is not None, element_id
    return option.group(1) if option.group(1) is not None else option.group(2)


def test_the_training_forms_defaults_are_the_apis() -> None:
    defaults = AnfisSettings()
    assert int(_input_value("tr-epochs")) == defaults.epochs
    assert int(_input_value("tr-mfs")) == defaults.mfs_per_input
    assert _first_option("tr-mf-type") == defaults.mf_type
    assert _first_option("tr-method") == defaults.method
    assert "(default)" not in PAGE  # a default is always shown with its value
