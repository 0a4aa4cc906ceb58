"""Bad input is refused with errors that say what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.doa import DoaConfig, DoaProcessor, custom, get_array
from doanet.common.doa.arrays import MicArray


def test_wrong_channel_count_short_block_and_nan_are_refused() -> None:
    proc = DoaProcessor(get_array("kinect"))
    with pytest.raises(ValueError, match=r"\(4, n_samples\)"):
        proc.analyze(np.zeros((6, 8000)))
    with pytest.raises(ValueError, match="shorter than one frame"):
        proc.analyze(np.zeros((4, 100)))
    for value, at in ((np.nan, 7), (np.inf, 0), (-np.inf, 7935)):  # the first and the last analysed sample
        bad = np.zeros((4, 8000))
        bad[1, at] = value
        with pytest.raises(ValueError, match="NaN or inf"):
            proc.analyze(bad)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"band_hz": (300.0, 9000.0)}, "band_hz"), ({"hop": 0}, "hop"), ({"method": "esprit"}, "method"),
     ({"max_sources": 0}, "max_sources"), ({"onset_decay": 1.5}, "onset_decay"),
     ({"onset_run_weight": 0.0}, "onset_run_weight")],
)
def test_bad_config_names_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(ValueError, match=key):
        DoaConfig(**kwargs)  # type: ignore[arg-type]


def test_array_errors() -> None:
    with pytest.raises(ValueError, match="unknown array"):
        get_array("kinect2")
    with pytest.raises(ValueError, match="shape"):
        MicArray("x", np.zeros((3, 2)), False, "none")
    with pytest.raises(ValueError, match="partition"):
        MicArray("x", np.eye(3), True, "none", groups=((0, 1),))
    with pytest.raises(ValueError, match="along the sensor y axis"):
        custom([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]])
