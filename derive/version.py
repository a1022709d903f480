"""The elsync version (every generated file's banner and manifest carry it)."""

__version__ = "0.1.0"
