"""Random vertical rail profiles from a spatial PSD (spectral representation, FFT).

A sample is the trigonometric sum

    r(x) = sum_k a_k cos(Omega_k x + phi_k),  a_k = sqrt(2 S(Omega_k) dOmega)

over the wavenumbers Omega_k = k dOmega (dOmega = 2 pi / L) inside a band, with
independent uniform random phases phi_k (Shinozuka's spectral representation). Its
variance is exactly sum a_k² / 2 = ∫ S dOmega over the band, it is Gaussian in the limit
of many terms, and it is periodic with period L. Because the sum is known exactly, a
profile can be evaluated without interpolation on any uniform set of points
``x = offset + n dx`` by one inverse FFT per offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.model.spectra import TrackSpectrum

__all__ = ["ProfileSample", "profile_sample"]


@dataclass(frozen=True)
class ProfileSample:
    """One random profile: complex amplitudes on the wavenumber grid.

    Attributes
    ----------
    coefficients : ndarray, (n_points // 2 + 1,) complex
        a_k exp(i phi_k); zero outside the band.
    spacing_m : float
        dx, the sampling step along the track, m.
    n_points : int
        Samples per period L = n_points dx.
    """

    coefficients: np.ndarray
    spacing_m: float
    n_points: int

    @property
    def period_m(self) -> float:
        """L, m."""
        return self.spacing_m * self.n_points

    @property
    def wavenumbers_rad_per_m(self) -> np.ndarray:
        """Omega_k, rad/m."""
        return 2.0 * np.pi * np.arange(self.coefficients.size) / self.period_m

    def evaluate(self, offset_m: float = 0.0) -> np.ndarray:
        """r(offset + n dx) for n = 0 .. n_points - 1, m (exact, no interpolation)."""
        shifted = self.coefficients * np.exp(1j * self.wavenumbers_rad_per_m * offset_m)
        return np.fft.irfft(shifted * (self.n_points / 2.0), n=self.n_points)

    def variance_m2(self) -> float:
        """Exact variance of the sample, m² (sum a_k² / 2)."""
        return float(0.5 * np.sum(np.abs(self.coefficients) ** 2))


def profile_sample(
    spectrum: TrackSpectrum,
    spacing_m: float,
    n_points: int,
    band_rad_per_m: tuple[float, float],
    rng: np.random.Generator,
) -> ProfileSample:
    """Draw one profile of ``spectrum`` with wavenumbers inside ``band_rad_per_m``.

    Parameters
    ----------
    spectrum : TrackSpectrum
        Spatial one-sided PSD S(Omega), m²/(rad/m).
    spacing_m : float
        Sampling step dx, m; the Nyquist wavenumber pi/dx must exceed the band top.
    n_points : int
        Even number of points per period L = n_points dx; dOmega = 2 pi / L should be
        well below the band bottom.
    band_rad_per_m : (float, float)
        Wavenumber band kept, rad/m.
    rng : numpy.random.Generator
        Source of the random phases (seed it for reproducibility).
    """
    low, high = band_rad_per_m
    if n_points % 2 or n_points < 4:
        raise ValueError(f"n_points = {n_points}: need an even number >= 4")
    if not 0.0 < low < high < np.pi / spacing_m:
        raise ValueError(
            f"band ({low}, {high}) rad/m must lie inside (0, pi/dx = {np.pi / spacing_m:.4g})"
        )
    d_omega = 2.0 * np.pi / (n_points * spacing_m)
    omega = d_omega * np.arange(n_points // 2 + 1)
    inside = (omega >= low) & (omega <= high)
    amplitude = np.zeros_like(omega)
    amplitude[inside] = np.sqrt(2.0 * spectrum.spatial_psd(omega[inside]) * d_omega)
    phase = rng.uniform(0.0, 2.0 * np.pi, omega.size)
    return ProfileSample(amplitude * np.exp(1j * phase), float(spacing_m), int(n_points))
