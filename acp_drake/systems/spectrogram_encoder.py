"""The FFT force encoding's input: the wrench buffer turned into a per-axis log spectrogram."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from acp_drake.learning.spectrogram import SpectrogramConfig, spectrogram, spectrogram_shape


class SpectrogramEncoder(LeafSystem):
    """wrench_buffer (buffer_size x 6, oldest first, the ForceTorqueSensor's output) ->
    spectrogram (6 x 30 x 17 by default, flattened row-major).

    Computed on demand: Drake caches the output until the buffer changes, and the 10 Hz policy
    is its only reader, so it costs one STFT per policy tick. The newest `n_samples` of the
    buffer are used.
    """

    def __init__(self, config: SpectrogramConfig | None = None, *,
                 buffer_size: int = 1000) -> None:
        super().__init__()
        self._config = SpectrogramConfig() if config is None else config
        if buffer_size < self._config.n_samples:
            raise ValueError(f"the wrench buffer holds {buffer_size} samples, the spectrogram "
                             f"needs {self._config.n_samples}")
        self._buffer_size = int(buffer_size)
        self.shape = spectrogram_shape(self._config)
        self._input = self.DeclareVectorInputPort("wrench_buffer", 6 * self._buffer_size)
        self.DeclareVectorOutputPort("spectrogram", int(np.prod(self.shape)), self._calc)

    @property
    def config(self) -> SpectrogramConfig:
        """The STFT settings this encoder applies (the policy's, when deployed)."""
        return self._config

    def _calc(self, context: Context, output: BasicVector) -> None:
        window = self._input.Eval(context).reshape(self._buffer_size, 6)
        window = window[-self._config.n_samples:]
        output.SetFromVector(spectrogram(window, self._config).ravel())
