"""Array geometries and what each can measure."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from doanet.common.doa import ARRAYS, custom, get_array


def test_kinect_follows_table_6_1_on_the_sensor_y_axis() -> None:
    arr = get_array("kinect")
    assert np.allclose(arr.positions_m[:, 1], [-0.115, 0.035, 0.075, 0.115])
    assert np.allclose(arr.positions_m[:, [0, 2]], 0.0)
    assert arr.ambiguity == "front_back" and not arr.measures_elevation


def test_capabilities_of_builtin_arrays() -> None:
    caps = {n: (get_array(n).measures_elevation, get_array(n).ambiguity, get_array(n).n_mics) for n in ARRAYS}
    assert caps == {
        "kinect": (False, "front_back", 4),
        "respeaker_4mic": (False, "none", 4),
        "respeaker_6mic": (False, "none", 6),
        "nao_v4": (True, "mirror", 4),
        "composite_3d": (True, "front_back", 8),
    }
    assert np.allclose(np.linalg.norm(get_array("respeaker_6mic").positions_m, axis=1), 0.0463)
    assert get_array("composite_3d").groups == ((0, 1, 2, 3), (4, 5, 6, 7))
    assert get_array("nao_v4").half_space is not None and get_array("nao_v4").half_space[2] > 0  # type: ignore[index]
    assert get_array("nao_v4").mirror_normal == get_array("nao_v4").half_space  # what its frames carry
    assert get_array("kinect").mirror_normal is None


def test_custom_infers_capabilities() -> None:
    tetra = custom([[0.05, 0, 0], [-0.05, 0.05, 0], [-0.05, -0.05, 0], [0, 0, 0.06]])
    assert tetra.measures_elevation and tetra.ambiguity == "none" and tetra.half_space is None
    square = custom([[0.03, 0, 0], [0, 0.03, 0], [-0.03, 0, 0], [0, -0.03, 0]])
    assert not square.measures_elevation and square.ambiguity == "none"
    line = custom([[0, -0.1, 0], [0, 0.0, 0], [0, 0.1, 0]])
    assert line.ambiguity == "front_back" and not line.measures_elevation
    wall = custom([[0, -0.1, 0], [0, 0.1, 0], [0, 0, 0.1]])
    assert wall.ambiguity == "front_back" and wall.measures_elevation


def test_the_agent_publishes_the_nao_mirror_with_its_plane_normal() -> None:
    from doanet.common.codec import decode, encode
    from doanet.common.counters import Counters
    from doanet.common.messages import DoaFrame
    from doanet.services.doa_agent.detectors import Sensor, published_ambiguity
    from doanet.services.doa_agent.service import DoaAgent

    nao = get_array("nao_v4")
    assert published_ambiguity(get_array("kinect")) == ("front_back", None)
    assert published_ambiguity(nao) == ("mirror", nao.half_space)
    counters = Counters(logging.getLogger("test"))
    frame = DoaAgent(Sensor("nao1", 0.05, *published_ambiguity(nao)), counters).frame(1, ())
    sent = decode(encode(frame), DoaFrame)
    assert sent.ambiguity == "mirror" and sent.mirror_normal == pytest.approx(nao.half_space)
