"""The version of the ridepsd distribution (one home, read by the cache keys and the CLI)."""

__version__ = "0.2.0"
