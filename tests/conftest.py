"""Shared fixtures."""

import pytest


@pytest.fixture(scope="session")
def llm_cache_dir(tmp_path_factory):
    """One LLM cache directory for the session: the re-quantised model is made once in it
    (llm.requantize), prefix KV caches accumulate beside it."""
    return tmp_path_factory.mktemp("llm-cache")


@pytest.fixture
def procs(tmp_path):
    """The bus tests' child processes (``test_serve_e2e.Procs``), stopped after the test."""
    from test_serve_e2e import Procs

    ps = Procs(tmp_path)
    yield ps
    ps.cleanup()
