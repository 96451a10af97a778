"""Per-axis log spectrogram of ~1 s of wrench for the FFT force encoder (pure numpy).

The paper feeds a 6 x 30 x 17 spectrogram to its force encoder (REFERENCE.md section 4: 0-200 Hz
kept, 30 frequency bins, 17 time frames). For this project's 1 kHz wrench buffer (1000 samples,
oldest first) the short-time Fourier transform that gives exactly that shape is:

* a Hann window of ``n_fft = 128`` samples (128 ms), so the bins are 1000 / 128 = 7.8 Hz apart;
* a hop of 54 samples, so 1 + (1000 - 128) // 54 = 17 frames cover 0.972 s of the second;
* bins 0..29 kept: 0 to 227 Hz. That holds the useful band of the contact forces (the press,
  the stick-slip and the impacts of a 500 Hz controlled arm) and drops the upper half of the
  spectrum, where the 1 kHz sensor has only noise and aliasing;
* the amplitude scaled by the window's sum (a constant force F reads F in bin 0), then
  ``log(eps + |X|)`` with ``eps = 1e-3`` N (or N m): the sensor noise (about 5 mN per bin) sits
  above the floor and a 30 N press is only ~10 units higher, so both reach the encoder.

The amplitude drops the sign of the force: a push and a pull of 3 N read alike. With
``signed_dc`` (off by default, the paper's spectrogram) bin 0, each frame's windowed mean
and a real number, is kept signed instead, as ``sign(X0) log(1 + |X0| / eps)``: 0 for no
force, monotone in the signed force, as large as the other bins' range.

Every function is vectorised over leading batch dimensions.
"""

# No `from __future__ import annotations`: the policy config reads SpectrogramConfig with
# yaml_load_typed, which needs the field types at run time.
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SpectrogramConfig", "spectrogram", "spectrogram_shape"]


@dataclass
class SpectrogramConfig:
    """STFT settings; the defaults give 6 x 30 x 17 from 1000 samples at 1 kHz (module doc)."""

    sample_rate: float = 1000.0  # wrench samples per second [Hz]
    n_samples: int = 1000  # length of the wrench window (1 s at 1 kHz)
    n_fft: int = 128  # Hann window length [samples]
    hop: int = 54  # frame hop [samples]
    n_bins: int = 30  # frequency bins kept, from 0 Hz
    eps: float = 1e-3  # floor of the log amplitude [N or N m]
    signed_dc: bool = False  # bin 0 as a signed log of the windowed mean (module doc)


def spectrogram_shape(config: SpectrogramConfig | None = None) -> tuple[int, int, int]:
    """(channels, bins, frames) of `spectrogram` under `config`: (6, 30, 17) by default."""
    cfg = SpectrogramConfig() if config is None else config
    frames = 1 + (cfg.n_samples - cfg.n_fft) // cfg.hop
    return 6, cfg.n_bins, frames


def _check(cfg: SpectrogramConfig) -> None:
    if not (0 < cfg.n_fft <= cfg.n_samples and cfg.hop > 0):
        raise ValueError(f"need 0 < n_fft <= n_samples and hop > 0, got {cfg}")
    if not 0 < cfg.n_bins <= cfg.n_fft // 2 + 1:
        raise ValueError(f"n_bins must be in [1, n_fft // 2 + 1], got {cfg.n_bins}")
    if not cfg.eps > 0.0:
        raise ValueError(f"eps must be > 0, got {cfg.eps}")


def spectrogram(wrench: ArrayLike, config: SpectrogramConfig | None = None) -> NDArray[np.float32]:
    """Log-amplitude spectrogram (..., 6, n_bins, frames) of wrench windows (..., n_samples, 6),
    oldest sample first; the last frame ends at the newest sample."""
    cfg = SpectrogramConfig() if config is None else config
    _check(cfg)
    w = np.asarray(wrench, dtype=np.float64)
    if w.ndim < 2 or w.shape[-2:] != (cfg.n_samples, 6):
        raise ValueError(f"wrench must have shape (..., {cfg.n_samples}, 6), got {w.shape}")
    _, n_bins, frames = spectrogram_shape(cfg)
    # Frames are aligned to the newest sample, so the most recent contact is always seen.
    start = cfg.n_samples - cfg.n_fft - (frames - 1) * cfg.hop
    idx = start + cfg.hop * np.arange(frames)[:, None] + np.arange(cfg.n_fft)[None, :]
    x = np.swapaxes(w, -1, -2)[..., idx]  # (..., 6, frames, n_fft)
    window = np.hanning(cfg.n_fft + 2)[1:-1]  # periodic-like Hann without zero end samples
    spectrum = np.fft.rfft(x * window, axis=-1)[..., :n_bins]
    amplitude = np.abs(spectrum) / window.sum()
    out = np.log(cfg.eps + amplitude)
    if cfg.signed_dc:  # the DC term of a real signal is real: keep its sign
        dc_term = spectrum[..., 0].real / window.sum()
        out[..., 0] = np.sign(dc_term) * np.log1p(np.abs(dc_term) / cfg.eps)
    return np.swapaxes(out, -1, -2).astype(np.float32)
