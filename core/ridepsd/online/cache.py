"""On-disk cache of per-speed unit-spectrum responses.

One ``.npz`` file per speed, named by a SHA-256 key of everything that changes the
result (parameters, speed, frequency grid, solver settings, channels, code version).
Writes are atomic (a temporary file in the same folder, flushed, then ``os.replace``), so
two processes filling the same cache never leave a half-written file: the last complete
write wins and both are identical. Every load is verified (readable, the stored key
equals the expected key, shapes agree, CRC-32 of the data matches); anything else is
reported through the ``warn`` callback, removed and treated as missing.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
import zlib
from pathlib import Path

import numpy as np

from ridepsd._version import __version__
from ridepsd.errors import CacheWarning

__all__ = ["ResponseCache", "cache_key", "default_cache_dir"]


def default_cache_dir() -> Path:
    """``$RIDEPSD_CACHE_DIR``, else ``$XDG_CACHE_HOME/ridepsd``, else ``~/.cache/ridepsd``."""
    if os.environ.get("RIDEPSD_CACHE_DIR"):
        return Path(os.environ["RIDEPSD_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "ridepsd"


def cache_key(fields: dict) -> str:
    """SHA-256 hex digest of a JSON-serialisable description (plus the code version)."""
    text = json.dumps({"code_version": __version__, **fields}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    """CRC-32 of names, dtypes, shapes and data (an integrity check, computed without
    copying the arrays; the cache key itself is SHA-256)."""
    crc = 0
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        crc = zlib.crc32(f"{name}|{array.dtype}|{array.shape}".encode(), crc)
        crc = zlib.crc32(memoryview(array).cast("B"), crc)
    return f"crc32:{crc:08x}"


class ResponseCache:
    """A folder of verified per-speed result files.

    Parameters
    ----------
    directory : path
        Created when the first file is written (:meth:`check_writable` tries at once).
    warn : callable(str), optional
        Receives a message for every discarded file (default: ignore).
    """

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)

    def check_writable(self) -> None:
        """Raise OSError with the reason if files cannot be written here (creates the
        folder if missing; writes and removes a probe file)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=self.directory, prefix=".probe.") as handle:
            handle.write(b"ridepsd")
            handle.flush()
            os.fsync(handle.fileno())

    def path(self, key: str) -> Path:
        """File of a key."""
        return self.directory / f"{key}.npz"

    def load(self, key: str, expected_shapes: dict[str, tuple] | None = None):
        """Arrays stored under ``key`` (dict), or None if missing or invalid (then removed)."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
            stored_key = str(arrays.pop("__key__"))
            stored_sum = str(arrays.pop("__checksum__"))
        except Exception as error:  # corrupt/truncated zip, missing members, bad header
            return self._discard(path, f"unreadable ({type(error).__name__}: {error})")
        if stored_key != key:
            return self._discard(path, f"belongs to another key ({stored_key[:12]}...)")
        if _checksum(arrays) != stored_sum:
            return self._discard(path, "checksum mismatch (data changed on disk)")
        for name, shape in (expected_shapes or {}).items():
            if name not in arrays or arrays[name].shape != tuple(shape):
                got = arrays[name].shape if name in arrays else "missing"
                return self._discard(path, f"array {name!r} has shape {got}, expected {shape}")
        return arrays

    def save(self, key: str, arrays: dict[str, np.ndarray]) -> Path:
        """Write ``arrays`` under ``key`` atomically; returns the final path."""
        path = self.path(key)
        self.directory.mkdir(parents=True, exist_ok=True)
        payload = dict(arrays)
        payload["__key__"] = np.array(key)
        payload["__checksum__"] = np.array(_checksum(arrays))
        handle = tempfile.NamedTemporaryFile(
            dir=self.directory, prefix=f".{key[:16]}.", suffix=".tmp", delete=False
        )
        try:
            with handle:
                np.savez(handle, **payload)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(handle.name, path)
        except BaseException:
            Path(handle.name).unlink(missing_ok=True)
            raise
        return path

    def discard(self, key: str, reason: str) -> None:
        """Remove the file of ``key`` (reported through ``warn`` with ``reason``)."""
        self._discard(self.path(key), reason)

    def _discard(self, path: Path, reason: str):
        warnings.warn(
            f"cache file {path.name} discarded: {reason}; it will be recomputed",
            CacheWarning,
            stacklevel=3,
        )
        try:
            path.unlink(missing_ok=True)
        except OSError:  # a read-only cache: the file stays, and is not used
            pass
        return None
