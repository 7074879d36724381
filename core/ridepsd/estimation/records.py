"""Measured records: sampled vertical accelerations with the vehicle speed.

A record is uniformly sampled (one rate for all its channels). Samples that cannot be
trusted become NaN and every reason is counted, so nothing is silently lost:

- stamps out of order or repeated (the sample is dropped), gaps between stamps (the
  missing samples are NaN);
- non-finite samples (NaN, inf);
- a saturated sensor: samples at or beyond the channel's full scale (if given), or runs of
  samples at the record's largest magnitude;
- a stalled sensor: runs of identical values (:attr:`RecordChecks.stall_samples` long).

The spectral estimator then discards every Welch segment that holds a NaN
(:mod:`ridepsd.estimation.spectra`).
"""

from __future__ import annotations

import json
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ridepsd.errors import MeasurementWarning
from ridepsd.model.channels import MEASURABLE_CHANNELS

__all__ = [
    "MeasuredRecord",
    "RecordChecks",
    "load_npz",
    "mark_bad_samples",
    "read_csv",
    "record_from_samples",
    "save_npz",
    "write_csv",
]


@dataclass(frozen=True)
class RecordChecks:
    """How bad samples are recognised.

    Attributes
    ----------
    full_scale : dict of str -> float
        Per channel, the sensor's range, m/s²: samples with ``|x| >= full_scale`` are
        saturated. Channels not listed are checked by runs at their largest magnitude.
    saturation_run : int
        Consecutive samples at a channel's largest magnitude that mark saturation.
    stall_samples : int
        Consecutive identical samples that mark a stalled sensor.

    Gaps are the sample slots no stamp falls in (stamps rounded to the sample grid).
    """

    full_scale: dict = field(default_factory=dict)
    saturation_run: int = 3
    stall_samples: int = 16

    def __post_init__(self):
        if self.saturation_run < 2 or self.stall_samples < 2:
            raise ValueError("saturation_run and stall_samples must be >= 2")


@dataclass(frozen=True)
class MeasuredRecord:
    """Uniformly sampled measured channels and the speed.

    Attributes
    ----------
    sample_rate_hz : float
    start_s : float
        Time of sample 0, s.
    speed_mps : ndarray, (n,)
        Vehicle speed at each sample, m/s (>= 0, finite).
    channels : dict of str -> ndarray (n,)
        Vertical accelerations, m/s², NaN where a sample is missing or bad; names from
        :data:`ridepsd.model.channels.MEASURABLE_CHANNELS`.
    quality : dict of str -> int
        What was repaired, by reason (``gap_samples``, ``out_of_order``, ``duplicate``,
        ``<channel>:nonfinite``, ``<channel>:saturated``, ``<channel>:stalled``).
    """

    sample_rate_hz: float
    start_s: float
    speed_mps: np.ndarray
    channels: dict
    quality: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.speed_mps.shape[0]
        if not (np.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz = {self.sample_rate_hz!r}: need > 0")
        if self.speed_mps.ndim != 1 or np.any(~np.isfinite(self.speed_mps)):
            raise ValueError("speed_mps must be a finite 1-D array (interpolate gaps first)")
        if np.any(self.speed_mps < 0):
            raise ValueError("speed_mps must be >= 0")
        unknown = set(self.channels) - set(MEASURABLE_CHANNELS)
        if unknown:
            raise ValueError(
                f"channels {sorted(unknown)} cannot be measured here; "
                f"allowed: {', '.join(MEASURABLE_CHANNELS)}"
            )
        for name, values in self.channels.items():
            if values.shape != (n,):
                raise ValueError(f"channel {name!r} has shape {values.shape}, expected ({n},)")

    @property
    def n_samples(self) -> int:
        return self.speed_mps.size

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, s."""
        return self.start_s + np.arange(self.n_samples) / self.sample_rate_hz

    @property
    def distance_m(self) -> np.ndarray:
        """Track distance at each sample, m, from the speed (rectangle rule, 0 at sample 0)."""
        step = self.speed_mps / self.sample_rate_hz
        return np.concatenate([[0.0], np.cumsum(step[:-1])])


def record_from_samples(
    time_s: np.ndarray,
    speed_mps: np.ndarray,
    channels: dict,
    *,
    sample_rate_hz: float | None = None,
    checks: RecordChecks | None = None,
) -> MeasuredRecord:
    """A checked :class:`MeasuredRecord` from stamped samples.

    Parameters
    ----------
    time_s : ndarray, (n,)
        Sample stamps, s (may hold gaps, repeats and stamps out of order).
    speed_mps : ndarray, (n,)
        Speed at each stamp, m/s (NaN where unknown: interpolated from its neighbours).
    channels : dict of str -> ndarray (n,)
        Accelerations, m/s².
    sample_rate_hz : float, optional
        Default: from the median stamp step.
    checks : RecordChecks, optional

    Examples
    --------
    >>> import numpy as np
    >>> t = np.array([0.0, 0.001, 0.002, 0.004, 0.003, 0.005])
    >>> rec = record_from_samples(t, np.full(6, 20.0), {"wheel1_acc": np.arange(6.0)})
    >>> rec.n_samples, rec.quality["out_of_order"], rec.quality["gap_samples"]
    (6, 1, 1)
    """
    checks = checks or RecordChecks()
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    data = {name: np.asarray(values, dtype=float) for name, values in channels.items()}
    if t.ndim != 1 or t.size < 2 or v.shape != t.shape:
        raise ValueError("time_s and speed_mps must be 1-D arrays of one length >= 2")
    for name, values in data.items():
        if values.shape != t.shape:
            raise ValueError(f"channel {name!r} has shape {values.shape}, expected {t.shape}")
    if np.any(~np.isfinite(t)):
        raise ValueError("time_s holds non-finite stamps")
    quality: Counter = Counter()
    # stamps that go backwards (against the running maximum) are dropped
    ahead = t >= np.maximum.accumulate(np.concatenate([[-np.inf], t[:-1]]))
    quality["out_of_order"] = int(np.count_nonzero(~ahead))
    t, v = t[ahead], v[ahead]
    data = {name: values[ahead] for name, values in data.items()}
    steps = np.diff(t)
    if sample_rate_hz is None:
        positive = steps[steps > 0]
        if positive.size == 0:
            raise ValueError("time_s does not advance")
        sample_rate_hz = 1.0 / float(np.median(positive))
        # refined over the whole span (a median step carries the stamps' rounding)
        span = float(np.rint((t[-1] - t[0]) * sample_rate_hz))
        if span > 0:
            sample_rate_hz = span / float(t[-1] - t[0])
    index = np.rint((t - t[0]) * sample_rate_hz).astype(np.int64)
    first = np.concatenate([[True], np.diff(index) > 0])
    quality["duplicate"] = int(np.count_nonzero(~first))
    index, t, v = index[first], t[first], v[first]
    data = {name: values[first] for name, values in data.items()}
    n = int(index[-1]) + 1
    quality["gap_samples"] = n - index.size
    known = np.isfinite(v)
    if not known.any():
        raise ValueError("speed_mps holds no finite value")
    speed = np.interp(np.arange(n), index[known], v[known])
    uniform = {}
    for name, values in data.items():
        quality[f"{name}:nonfinite"] = int(np.count_nonzero(~np.isfinite(values)))
        values = np.where(np.isfinite(values), values, np.nan)
        column = np.full(n, np.nan)
        column[index] = values
        uniform[name] = mark_bad_samples(name, column, checks, quality)
    bad = {k: c for k, c in quality.items() if c and k != "gap_samples"}
    if bad or quality["gap_samples"]:
        warnings.warn(
            "measured record repaired: "
            + ", ".join(f"{k} {c}" for k, c in sorted(quality.items()) if c),
            MeasurementWarning,
            stacklevel=2,
        )
    return MeasuredRecord(
        sample_rate_hz=float(sample_rate_hz),
        start_s=float(t[0]),
        speed_mps=speed,
        channels=uniform,
        quality={k: int(c) for k, c in quality.items()},
    )


def _runs(mask: np.ndarray, length: int) -> np.ndarray:
    """Samples inside runs of at least ``length`` consecutive True values of ``mask``."""
    out = np.zeros_like(mask)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= length:
            out[start:stop] = True
    return out


def mark_bad_samples(
    name: str, x: np.ndarray, checks: RecordChecks, quality: Counter
) -> np.ndarray:
    """``x`` (m/s², (n,)) with saturated and stalled samples set to NaN, counted in
    ``quality`` under ``<name>:saturated`` and ``<name>:stalled``."""
    x = x.copy()
    finite = np.isfinite(x)
    if not finite.any():
        return x
    magnitude = np.abs(np.where(finite, x, 0.0))
    if name in checks.full_scale:
        saturated = finite & (magnitude >= checks.full_scale[name])
    else:
        saturated = _runs(finite & (magnitude >= magnitude.max()), checks.saturation_run)
    same = np.concatenate([[False], np.diff(x) == 0.0])  # x[i] == x[i - 1]
    stalled = _runs(same, checks.stall_samples - 1)
    stalled |= np.concatenate([stalled[1:], [False]])  # the first sample of each run
    stalled &= ~saturated
    quality[f"{name}:saturated"] += int(np.count_nonzero(saturated))
    quality[f"{name}:stalled"] += int(np.count_nonzero(stalled))
    x[saturated | stalled] = np.nan
    return x


def _cell(text: str) -> float:
    """One CSV cell: empty or ``nan`` a missing sample; anything else must be a number."""
    text = text.strip()
    if text.lower() in ("", "nan"):
        return float("nan")
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None


def read_csv(path, *, checks: RecordChecks | None = None) -> MeasuredRecord:
    """A record from a CSV file with header ``time_s,speed_mps,<channel>,...``.

    Empty or ``nan`` cells are missing samples. Raises ValueError naming the file (and
    the row, for a cell that is not a number or a row of another length) for a missing
    file, a folder, a missing column, an unknown channel or no samples.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: a folder, not a record CSV")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    with path.open() as handle:
        header = [name.strip() for name in handle.readline().strip().split(",")]
    if header[:2] != ["time_s", "speed_mps"] or len(header) < 3:
        raise ValueError(
            f"{path}: the header must start 'time_s,speed_mps' and name at least one "
            f"channel ({', '.join(MEASURABLE_CHANNELS)}); got {','.join(header)!r}"
        )
    unknown = [name for name in header[2:] if name not in MEASURABLE_CHANNELS]
    if unknown:
        raise ValueError(f"{path}: unknown channels {unknown}; allowed: {MEASURABLE_CHANNELS}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", UserWarning)  # numpy's "input contained no data"
            table = np.loadtxt(
                path, delimiter=",", skiprows=1, ndmin=2, dtype=float, converters=_cell
            )
    except UserWarning:
        raise ValueError(f"{path}: no samples below the header") from None
    except ValueError as error:
        raise ValueError(f"{path}: {str(error).split('; use')[0]}") from None
    if table.shape[1] != len(header):
        raise ValueError(f"{path}: rows have {table.shape[1]} values, the header {len(header)}")
    channels = {name: table[:, 2 + i] for i, name in enumerate(header[2:])}
    return record_from_samples(table[:, 0], table[:, 1], channels, checks=checks)


def write_csv(record: MeasuredRecord, path) -> Path:
    """Write ``record`` in the format :func:`read_csv` reads (missing samples ``nan``)."""
    path = Path(path)
    names = list(record.channels)
    table = np.column_stack([record.time_s, record.speed_mps, *record.channels.values()])
    header = ",".join(["time_s", "speed_mps", *names])
    formats = ["%.12g"] + ["%.9g"] * (table.shape[1] - 1)  # stamps to 1 us over 1e6 s
    np.savetxt(path, table, fmt=formats, delimiter=",", header=header, comments="")
    return path


def save_npz(record: MeasuredRecord, path, meta: dict) -> None:
    """``record`` as ``<path>.npz`` (speed and channels, float32) and ``<path>.json``
    (``sample_rate_hz`` and ``meta``): compact ground truth for tests (:func:`load_npz`).
    ``path`` is the name without suffix (it may hold dots)."""
    np.savez_compressed(
        f"{path}.npz",
        speed_mps=record.speed_mps.astype(np.float32),
        **{name: values.astype(np.float32) for name, values in record.channels.items()},
    )
    Path(f"{path}.json").write_text(
        json.dumps({"sample_rate_hz": record.sample_rate_hz, **meta}, indent=1)
    )


def load_npz(path, channels=None) -> tuple[MeasuredRecord, dict]:
    """(record, meta) written by :func:`save_npz`; ``channels``: the ones to read
    (default all). Starts at 0 s, as written."""
    meta = json.loads(Path(f"{path}.json").read_text())
    data = np.load(f"{path}.npz")
    names = channels or [n for n in data.files if n != "speed_mps"]
    record = MeasuredRecord(
        float(meta["sample_rate_hz"]),
        0.0,
        data["speed_mps"].astype(float),
        {name: data[name].astype(float) for name in names},
    )
    return record, meta
