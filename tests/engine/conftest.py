import pytest


@pytest.fixture(autouse=True)
def _assembly_cache(tmp_path_factory, monkeypatch):
    """Keep packed assemblies of the tests out of the user's cache (one cache per test session)."""
    monkeypatch.setenv("CDEM_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "assembly-cache"))
