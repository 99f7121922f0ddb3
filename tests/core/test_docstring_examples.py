"""The worked examples in the core docstrings are reference tests too: run them with doctest."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "xsarm_twist.core.lie",
    "xsarm_twist.core.urdf",
    "xsarm_twist.core.model",
    "xsarm_twist.core.px100_closed_form",
    "xsarm_twist.core.kinematics",
    "xsarm_twist.core.estimators",
    "xsarm_twist.core.task_paths",
    "xsarm_twist.core.contract",
    "xsarm_twist.core.resolved_rate",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no worked example"
    assert result.failed == 0
