"""Fixtures that several test files share."""

import pytest

from replearn.model.loading import load_robot


@pytest.fixture(scope="module")
def panda():
    """The Panda (example-robot-data), loaded once per test file."""
    return load_robot("panda")
