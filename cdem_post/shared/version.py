"""The toolkit's version: the one place it is written (pyproject.toml reads it, ``--version`` of both
commands prints it, the docs show it, CITATION.cff and CHANGELOG.md are checked against it)."""

__version__ = "0.2.0"
