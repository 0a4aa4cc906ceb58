"""``doanet doa analyze FILE``: a recording through the DOA pipeline, one JSON line per block.

Each line carries the ``DoaFrame`` fields (``t_ns`` counts from the start of the
file), so thresholds, band and method can be tuned offline on real recordings, and
what the block gave the pipeline: ``power_db`` (band power, dBFS), ``active_frames``
of ``n_frames`` inside the event gate and ``onset_bins``, the direct-path bins that
voted (a block with too few gives no detection).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict

from doanet.common.config import ConfigError
from doanet.common.doa.processor import DoaProcessor
from doanet.common.messages import DoaFrame
from doanet.services.doa_agent.audio import AudioError, FileSource
from doanet.services.doa_agent.config import AnalyzeConfig


def main(cfg: AnalyzeConfig) -> int:
    array = cfg.mic_array()
    try:
        source = FileSource(cfg.file, array.n_mics, cfg.fs_hz, cfg.block_s, cfg.channels, realtime=False,
                            start_ns=0)
    except AudioError as exc:
        raise ConfigError(str(exc)) from None
    processor = DoaProcessor(array, cfg.processing())
    for seq, block in enumerate(source.blocks(), start=1):
        analysis = processor.process(block.samples)
        frame = DoaFrame(cfg.sensor_id, seq, block.t_ns, tuple(), math.radians(cfg.sigma_deg),
                         array.ambiguity, array.mirror_normal)
        line = asdict(frame)
        line["detections"] = [asdict(d) for d in analysis.detections]
        line.update(power_db=analysis.power_db, active_frames=analysis.active_frames, n_frames=analysis.n_frames,
                    onset_bins=analysis.onset_bins)
        print(json.dumps(line), flush=True)
    return 0

