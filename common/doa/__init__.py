"""Pure signal-processing cores of the doa-agent: arrays, STFT, events, SRP-PHAT/NormMUSIC, peaks.

The agent builds one :class:`DoaProcessor` per array and feeds it (n_mics, n_samples) blocks::

    from doanet.common.doa import DoaConfig, DoaProcessor, get_array
    proc = DoaProcessor(get_array("kinect"), DoaConfig(fs_hz=16000))
    result = proc.process(block)          # BlockAnalysis; result.detections -> DoaDetection(...)

No zenoh, sounddevice, cv2 or pyroomacoustics imports and no I/O in this package.
"""

from doanet.common.doa.arrays import ARRAYS, SPEED_OF_SOUND_M_S, MicArray, custom, get_array
from doanet.common.doa.processor import (
    BlockAnalysis,
    DoaConfig,
    DoaDetection,
    DoaProcessor,
    StreamState,
    analyze_block,
)

__all__ = [
    "ARRAYS",
    "SPEED_OF_SOUND_M_S",
    "BlockAnalysis",
    "DoaConfig",
    "DoaDetection",
    "DoaProcessor",
    "MicArray",
    "StreamState",
    "analyze_block",
    "custom",
    "get_array",
]
