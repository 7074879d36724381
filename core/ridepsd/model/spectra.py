"""Vertical rail irregularity spectra and their spatial -> temporal conversion.

Conventions (one place for all of them):

- A *spatial* PSD ``S_s(Omega)`` is one-sided, in m²/(rad/m), over the wavenumber
  ``Omega`` in rad/m (wavelength = 2 pi / Omega); its integral over Omega is the
  profile variance in m².
- A vehicle at speed v sees the temporal one-sided PSD per rad/s
  ``S_t(omega) = S_s(Omega) / v`` with ``omega = Omega v`` (section 2.2).
- What leaves this module for the solvers is the one-sided PSD **per Hz**:
  ``S_f(f) = 2 pi S_t(2 pi f)``, in m²/Hz, so the variance is ``∫ S_f df``.

Spectra (``spectrum_by_name``):

- ``fra1`` ... ``fra6``: the paper's combination (section 6): the American (FRA)
  spectrum of eq. 60a for wavelengths of 1 m and longer, the Chinese short-wave
  spectrum of eq. 60b below 1 m. At the switch (Omega = 2 pi rad/m) eq. 60b is about
  15.8 times eq. 60a; the jump is part of the paper's model.
- ``fra1_only`` ... ``fra6_only``: eq. 60a alone over all wavelengths.
- ``german_low``, ``german_high``: the German high-speed vertical spectra of low / high
  disturbance, ``S = A_v Omega_c² / ((Omega² + Omega_r²)(Omega² + Omega_c²))``, read
  one-sided per rad/m as in the Chinese literature that tabulates them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "AMERICAN_ROUGHNESS_CM2_RAD_PER_M",
    "FRA_CLASSES",
    "SPECTRUM_FAMILIES",
    "TrackSpectrum",
    "american_psd",
    "check_spectrum_family",
    "chinese_short_wave_psd",
    "german_psd",
    "roughness_class",
    "roughness_class_bounds",
    "spatial_to_temporal_per_hz",
    "spectrum_by_name",
    "spectrum_for_class",
    "spectrum_names",
]

# Eq. 60a constants: roughness A_v in cm²·rad/m per FRA class, k and Omega_c (rad/m).
AMERICAN_ROUGHNESS_CM2_RAD_PER_M = {
    1: 1.2107,
    2: 1.0181,
    3: 0.6816,
    4: 0.5376,
    5: 0.2095,
    6: 0.0339,
}
AMERICAN_K = 0.25
# the FRA track classes, 1 (roughest) to 6 (smoothest)
FRA_CLASSES = tuple(sorted(AMERICAN_ROUGHNESS_CM2_RAD_PER_M))


def roughness_class_bounds() -> dict[int, tuple[float, float]]:
    """Each FRA class's range of A_v (cm²·rad/m): between the geometric means of its
    tabulated A_v and its neighbours' (class 1 unbounded above, class 6 below), so that
    an A_v between two classes belongs to the nearer one in dB."""
    classes = sorted(AMERICAN_ROUGHNESS_CM2_RAD_PER_M)
    values = [AMERICAN_ROUGHNESS_CM2_RAD_PER_M[c] for c in classes]
    bounds = {}
    for i, c in enumerate(classes):
        upper = np.inf if i == 0 else float(np.sqrt(values[i - 1] * values[i]))
        lower = 0.0 if i == len(classes) - 1 else float(np.sqrt(values[i] * values[i + 1]))
        bounds[c] = (lower, upper)
    return bounds


def roughness_class(a_v: float) -> int:
    """The FRA class whose range (:func:`roughness_class_bounds`) holds ``a_v``."""
    for c, (lower, upper) in roughness_class_bounds().items():
        if lower < a_v <= upper:
            return c
    raise ValueError(f"A_v = {a_v!r} cm² rad/m: need a positive roughness")


AMERICAN_CUTOFF_RAD_PER_M = 0.8245

GERMAN_ROUGHNESS_M2_RAD_PER_M = {"low": 4.032e-7, "high": 1.080e-6}
GERMAN_CUTOFF_RAD_PER_M = 0.8246
GERMAN_LOW_CUTOFF_RAD_PER_M = 0.0206

SWITCH_WAVELENGTH_M = 1.0


def american_psd(wavenumber_rad_per_m: np.ndarray, track_class: int) -> np.ndarray:
    """Eq. 60a: American (FRA) vertical profile PSD, one-sided, m²/(rad/m).

    ``S = k A_v Omega_c² / (Omega² (Omega² + Omega_c²))`` in cm²/(rad/m), times 1e-4.
    """
    if track_class not in AMERICAN_ROUGHNESS_CM2_RAD_PER_M:
        raise ValueError(
            f"track_class = {track_class!r}: FRA classes are {FRA_CLASSES[0]}..{FRA_CLASSES[-1]}"
        )
    omega = np.asarray(wavenumber_rad_per_m, dtype=float)
    a_v = AMERICAN_ROUGHNESS_CM2_RAD_PER_M[track_class]
    oc2 = AMERICAN_CUTOFF_RAD_PER_M**2
    psd_cm2 = AMERICAN_K * a_v * oc2 / (omega**2 * (omega**2 + oc2))
    return psd_cm2 * 1.0e-4


def chinese_short_wave_psd(wavenumber_rad_per_m: np.ndarray) -> np.ndarray:
    """Eq. 60b: Chinese short-wave PSD, converted to one-sided m²/(rad/m).

    ``S(f) = 0.036 f^-3.15`` in mm²/(cycle/m) with f = Omega / (2 pi) in cycles/m;
    ×1e-6 for m² and ÷2 pi for per rad/m.
    """
    spatial_cycles_per_m = np.asarray(wavenumber_rad_per_m, dtype=float) / (2.0 * np.pi)
    psd_mm2_per_cycle = 0.036 * spatial_cycles_per_m**-3.15
    return psd_mm2_per_cycle * 1.0e-6 / (2.0 * np.pi)


def german_psd(wavenumber_rad_per_m: np.ndarray, disturbance: str) -> np.ndarray:
    """German high-speed vertical spectrum (``disturbance`` 'low' or 'high'), m²/(rad/m)."""
    if disturbance not in GERMAN_ROUGHNESS_M2_RAD_PER_M:
        raise ValueError(f"disturbance = {disturbance!r}: allowed 'low', 'high'")
    omega = np.asarray(wavenumber_rad_per_m, dtype=float)
    oc2 = GERMAN_CUTOFF_RAD_PER_M**2
    or2 = GERMAN_LOW_CUTOFF_RAD_PER_M**2
    a_v = GERMAN_ROUGHNESS_M2_RAD_PER_M[disturbance]
    return a_v * oc2 / ((omega**2 + or2) * (omega**2 + oc2))


@dataclass(frozen=True)
class TrackSpectrum:
    """A named vertical irregularity spectrum.

    Attributes
    ----------
    name : str
        Stable name (``fra6``, ``german_low``, ...).
    family : str
        ``combined`` (eq. 60a above 1 m wavelength, 60b below), ``american`` or ``german``.
    level : int or str
        FRA class 1..6, or the German disturbance 'low' / 'high'.
    """

    name: str
    family: str
    level: int | str

    @property
    def switch_wavelengths_m(self) -> tuple[float, ...]:
        """Wavelengths where the PSD is discontinuous (to be points of a frequency grid)."""
        return (SWITCH_WAVELENGTH_M,) if self.family == "combined" else ()

    def spatial_psd(self, wavenumber_rad_per_m: np.ndarray) -> np.ndarray:
        """One-sided spatial PSD, m²/(rad/m), at wavenumbers in rad/m (all > 0)."""
        omega = np.asarray(wavenumber_rad_per_m, dtype=float)
        if np.any(~(omega > 0.0)):
            raise ValueError("wavenumbers must be positive and finite")
        if self.family == "german":
            return german_psd(omega, str(self.level))
        long_wave = american_psd(omega, int(self.level))
        if self.family == "american":
            return long_wave
        switch = 2.0 * np.pi / SWITCH_WAVELENGTH_M
        # Eq. 60a for wavelengths >= 1 m, eq. 60b for shorter ones (section 6).
        return np.where(omega <= switch, long_wave, chinese_short_wave_psd(omega))

    def temporal_psd_per_hz(self, frequency_hz: np.ndarray, speed_mps: float) -> np.ndarray:
        """One-sided PSD per Hz (m²/Hz) of the irregularity seen at speed ``speed_mps``."""
        return spatial_to_temporal_per_hz(self.spatial_psd, frequency_hz, speed_mps)

    def switch_frequencies_hz(self, speed_mps: float) -> tuple[float, ...]:
        """Temporal frequencies (Hz) of the discontinuities at ``speed_mps``."""
        return tuple(speed_mps / wavelength for wavelength in self.switch_wavelengths_m)

    @property
    def roughness(self) -> float | None:
        """A_v of the roughness-scaled part, cm²·rad/m (FRA classes; None for German)."""
        if self.family == "german":
            return None
        return AMERICAN_ROUGHNESS_CM2_RAD_PER_M[int(self.level)]

    def temporal_parts_per_hz(self, frequency_hz: np.ndarray, speed_mps: float) -> dict:
        """The temporal one-sided PSD per Hz (m²/Hz) split into the part that scales with
        the roughness (``long``: eq. 60a, or the whole German spectrum) and the fixed
        short-wave part of the combined spectra (``short``: eq. 60b below 1 m; zero for
        the others). They add up to :meth:`temporal_psd_per_hz`."""
        f = np.asarray(frequency_hz, dtype=float)
        total = self.temporal_psd_per_hz(f, speed_mps)
        if self.family != "combined":
            return {"long": total, "short": np.zeros_like(total)}
        long = f <= speed_mps / SWITCH_WAVELENGTH_M  # wavelength v / f >= 1 m
        return {"long": np.where(long, total, 0.0), "short": np.where(long, 0.0, total)}


def spatial_to_temporal_per_hz(spatial_psd, frequency_hz: np.ndarray, speed_mps: float):
    """Temporal one-sided PSD per Hz from a spatial one-sided PSD per rad/m.

    ``S_f(f) = 2 pi S_t(omega) = 2 pi S_s(omega / v) / v`` with ``omega = 2 pi f``
    (section 2.2: S_t = S_s / v). ``spatial_psd`` is a callable of wavenumber (rad/m).
    """
    if not speed_mps > 0.0:
        raise ValueError(f"speed_mps = {speed_mps!r}: must be > 0 m/s")
    frequency_hz = np.asarray(frequency_hz, dtype=float)
    wavenumber = 2.0 * np.pi * frequency_hz / speed_mps
    return 2.0 * np.pi * spatial_psd(wavenumber) / speed_mps


def spectrum_names() -> list[str]:
    """All names :func:`spectrum_by_name` accepts."""
    classes = sorted(AMERICAN_ROUGHNESS_CM2_RAD_PER_M)
    return (
        [f"fra{c}" for c in classes]
        + [f"fra{c}_only" for c in classes]
        + ["german_low", "german_high"]
    )


def spectrum_by_name(name: str) -> TrackSpectrum:
    """Irregularity spectrum by name (see the module docstring for the names).

    Parameters
    ----------
    name : str
        ``fra1`` .. ``fra6`` (FRA class with the paper's short-wave part below 1 m,
        eq. 60), ``fra1_only`` .. ``fra6_only`` (eq. 60a alone), ``german_low``,
        ``german_high``.

    Returns
    -------
    TrackSpectrum
        ``temporal_psd_per_hz(f, v)`` gives the one-sided per-Hz PSD (m²/Hz) seen at
        speed v (m/s).

    Raises
    ------
    ValueError
        For an unknown name, listing the valid ones.

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd import spectrum_by_name
    >>> fra6 = spectrum_by_name("fra6")
    >>> f"{fra6.temporal_psd_per_hz(np.array([10.0]), 100 / 3.6)[0]:.3e} m^2/Hz"
    '4.394e-09 m^2/Hz'
    """
    if name in ("german_low", "german_high"):
        return TrackSpectrum(name=name, family="german", level=name.split("_")[1])
    if name.startswith("fra"):
        body = name[3:]
        family = "combined"
        if body.endswith("_only"):
            body, family = body[: -len("_only")], "american"
        if body.isdigit() and int(body) in AMERICAN_ROUGHNESS_CM2_RAD_PER_M:
            return TrackSpectrum(name=name, family=family, level=int(body))
    raise ValueError(f"unknown spectrum {name!r}; allowed: {', '.join(spectrum_names())}")


SPECTRUM_FAMILIES = ("fra", "fra_only")


def check_spectrum_family(family: str) -> str:
    """``family`` if it is a class family (:data:`SPECTRUM_FAMILIES`: ``fra`` = FRA class
    with the paper's short-wave part, ``fra_only`` = eq. 60a alone) or a spectrum name;
    else ValueError listing both."""
    if family not in SPECTRUM_FAMILIES:
        try:
            spectrum_by_name(family)
        except ValueError:
            raise ValueError(
                f"spectrum {family!r}: give a class family ({', '.join(SPECTRUM_FAMILIES)}) "
                f"or a spectrum name ({', '.join(spectrum_names())})"
            ) from None
    return family


def spectrum_for_class(family: str, track_class: int) -> str:
    """The spectrum name of FRA class ``track_class`` (1..6) in ``family`` (``fra`` ->
    ``fraN``, ``fra_only`` -> ``fraN_only``); a spectrum name stands for itself."""
    return {"fra": f"fra{track_class}", "fra_only": f"fra{track_class}_only"}.get(family, family)
