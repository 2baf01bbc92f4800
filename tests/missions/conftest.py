"""Fixtures of the end-to-end mission tests: one MiniLM encoder and one working folder per session."""

import pytest

from perception.text_encoder import MiniLMEncoder


@pytest.fixture(scope="session")
def encoder():
    return MiniLMEncoder()


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    """Scans and recordings of the simulated missions (a scan written once serves every test)."""
    return tmp_path_factory.mktemp("missions")
