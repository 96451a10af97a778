"""The wrench spectrogram: exactly 6 x 30 x 17 from 1 s at 1 kHz, its frequency axis, its
alignment with the newest sample, and the LeafSystem that computes it in the diagram."""

from __future__ import annotations

import numpy as np
import pytest

from acp_drake.learning.spectrogram import SpectrogramConfig, spectrogram, spectrogram_shape
from acp_drake.systems.spectrogram_encoder import SpectrogramEncoder

RATE = 1000.0


def test_shape_is_exactly_6_by_30_by_17():
    assert spectrogram_shape() == (6, 30, 17)
    out = spectrogram(np.zeros((1000, 6)))
    assert out.shape == (6, 30, 17) and out.dtype == np.float32
    assert spectrogram(np.zeros((4, 2, 1000, 6))).shape == (4, 2, 6, 30, 17)
    with pytest.raises(ValueError, match="1000"):
        spectrogram(np.zeros((999, 6)))


def test_bins_cover_0_to_227_hz_and_a_tone_lands_in_its_bin():
    t = np.arange(1000) / RATE
    wrench = np.zeros((1000, 6))
    wrench[:, 0] = np.sin(2 * np.pi * 125.0 * t)  # 125 Hz = bin 16 (7.8125 Hz per bin)
    wrench[:, 4] = 0.3 * np.sin(2 * np.pi * 50.0 * t)
    wrench[:, 2] = 8.0  # a steady press: bin 0
    s = spectrogram(wrench)
    assert np.all(np.argmax(s[0], axis=0) == 16)
    assert np.all(np.argmax(s[4], axis=0) == round(50.0 / 7.8125))
    assert np.allclose(np.exp(s[2, 0]) - 1e-3, 8.0, rtol=1e-6)  # amplitude in N at DC
    assert (SpectrogramConfig().n_bins - 1) * RATE / SpectrogramConfig().n_fft == \
        pytest.approx(226.6, abs=0.1)


def test_log_floor_and_newest_sample_alignment():
    quiet = spectrogram(np.zeros((1000, 6)))
    assert np.allclose(quiet, np.log(1e-3))
    knock = np.zeros((1000, 6))
    knock[-3, 1] = 50.0  # an impact 3 ms ago: only the last frame sees it
    s = spectrogram(knock)
    assert s[1, :, -1].max() > np.log(1e-3) + 1.0
    assert np.allclose(s[1, :, :-1], np.log(1e-3))


def test_leaf_system_matches_the_function_and_uses_the_newest_samples():
    rng = np.random.default_rng(0)
    buffer = rng.normal(size=(1200, 6))
    system = SpectrogramEncoder(buffer_size=1200)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, buffer.ravel())
    out = system.GetOutputPort("spectrogram").Eval(context)
    assert out.shape == (6 * 30 * 17,)
    assert np.allclose(out.reshape(6, 30, 17), spectrogram(buffer[-1000:]))
    with pytest.raises(ValueError, match="needs 1000"):
        SpectrogramEncoder(buffer_size=500)


def test_signed_dc_keeps_the_direction_of_a_steady_force_and_leaves_the_other_bins():
    push = np.zeros((1000, 6))
    push[:, 0], push[:, 2] = 3.0, -3.0
    plain = spectrogram(push)
    assert np.allclose(plain[0], plain[2])  # the paper's amplitude: push and pull alike
    signed = spectrogram(push, SpectrogramConfig(signed_dc=True))
    assert np.allclose(signed[0, 0], np.log1p(3.0 / 1e-3), rtol=1e-5)
    assert np.allclose(signed[2, 0], -signed[0, 0])
    assert np.allclose(signed[:, 1:], plain[:, 1:])
    assert np.allclose(spectrogram(np.zeros((1000, 6)), SpectrogramConfig(signed_dc=True))[:, 0],
                       0.0)
