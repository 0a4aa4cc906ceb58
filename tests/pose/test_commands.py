"""``doanet pose analyze`` and ``doanet calibrate sigma`` as a user runs them; the live experiment on zenoh."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import zenoh

from doanet.services.calibrate.live import collect
from doanet.services.calibrate.pairs import Pairer, pair_errors
from doanet.services.cli import main as cli
from doanet.services.pose_agent.render import RenderNoise, render_board
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec
from tests.pose.helpers import BOARD, CAMERA, T_WORLD_BOARD, camera_of, sensor_facing_board

REPO = Path(__file__).parents[2]
CAMERA_YAML = str(REPO / "deploy" / "cameras" / "kinect_rgb_640x480.yaml")
SCENE = str(REPO / "deploy" / "poses" / "calibration_scene.toml")


def _analyze(capsys: pytest.CaptureFixture[str], image: Path, camera: str = CAMERA_YAML) -> tuple[int, str, str]:
    code = cli(["pose", "analyze", str(image), "--board", "9x6", "--square-m", "0.1", "--camera", camera])
    out, err = capsys.readouterr()
    return code, out, err


def test_pose_analyze_prints_the_pose_as_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    truth = sensor_facing_board(2.0, 15.0, -5.0)
    image = render_board(BOARD, CAMERA, camera_of(truth).inverse().compose(T_WORLD_BOARD), RenderNoise(),
                         np.random.default_rng(0))
    cv2.imwrite(str(tmp_path / "board.png"), image)
    code, out, _ = _analyze(capsys, tmp_path / "board.png")
    result = json.loads(out)
    assert code == 0 and result["found"] and result["corners"] == 54 and result["reprojection_rms_px"] < 0.3
    assert math.dist(result["T_world_sensor"]["position_m"], truth.position_m) < 0.01
    assert result["T_world_sensor"]["yaw_deg"] == pytest.approx(math.degrees(truth.yaw_rad), abs=0.3)
    assert len(result["T_board_camera"]["orientation_xyzw"]) == 4


def test_pose_analyze_failures_are_clear(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640), 128, np.uint8))
    code, out, _ = _analyze(capsys, tmp_path / "blank.png")
    assert code == 1 and json.loads(out) == {"image": str(tmp_path / "blank.png"), "found": False,
                                             "reason": "no 9x6 checkerboard (inner corners) in view"}
    (tmp_path / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\nbroken")
    code, out, err = _analyze(capsys, tmp_path / "corrupt.png")
    assert code == 2 and out == "" and "corrupt.png' cannot be decoded" in err
    (tmp_path / "cam.yaml").write_text("image_width: 640\n")
    code, _, err = _analyze(capsys, tmp_path / "blank.png", str(tmp_path / "cam.yaml"))
    assert code == 2 and "lacks ['camera_matrix', 'distortion_coefficients', 'image_height']" in err
    assert cli(["pose", "analyze", str(tmp_path / "blank.png"), "--board", "8x6", "--camera", CAMERA_YAML]) == 2
    assert "half turn" in capsys.readouterr().err


def test_calibrate_sigma_in_simulation_writes_report_and_figures(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    code = cli(["calibrate", "sigma", "--stops", "25", "--sim-sigma-deg", "3", "--out-dir", str(tmp_path),
                "--save-pairs", str(tmp_path / "pairs.jsonl")])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["used"] >= 20
    assert abs(report["reported_vs_true_spread"]) < 0.15
    assert report["sigma_to_configure"]["sigma_deg"] == pytest.approx(3.0, rel=0.35)
    assert {"mean_abs", "variance_deg2", "bias", "std", "sigma"} <= set(report["e_phi_deg"])
    for name in ("fig65.png", "fig66.png", "sigma_report.json"):
        assert (tmp_path / name).stat().st_size > 1000
    # the saved pairs give the same answer offline
    assert cli(["calibrate", "sigma", "--source", "file", "--pairs-file", str(tmp_path / "pairs.jsonl"),
                "--no-plots"]) == 0
    assert json.loads(capsys.readouterr().out)["e_phi_deg"] == report["e_phi_deg"]


def test_live_calibration_with_real_agents(router_endpoint: str, client: zenoh.Session, tmp_path: Path) -> None:
    """A checkerboard pose-agent and a bearings doa-agent as processes; pairs collected off zenoh."""
    epoch = time.time_ns()
    env = {"DOANET_SITE": "cal", "DOANET_CONNECT": router_endpoint, "DOANET_SCENE": SCENE,
           "DOANET_SCENE_EPOCH_NS": str(epoch)}
    group = ProcessGroup(tmp_path / "logs")
    try:
        group.start(ProcessSpec("pose", ("pose-agent", "--config", str(REPO / "deploy" / "poses" /
                                                                          "checkerboard_sim.toml")),
                                {**env, "DOANET_SEED": "1"}))
        group.start(ProcessSpec("doa", ("doa-agent",), {**env, "DOANET_SENSOR_ID": "kinect",
                                                         "DOANET_SOURCE": "bearings", "DOANET_SIGMA_DEG": "5",
                                                         "DOANET_SEED": "2"}))
        # The pose agent renders and reads 20 frames/s when it has a core; on a loaded machine it may manage
        # two, so pairs are allowed poses 0.6 s apart (the cart moves smoothly: interpolation still holds).
        pairer = Pairer("kinect", max_gap_ns=600_000_000)
        counters = collect(client, "cal", pairer, duration_s=150.0, stop=threading.Event(), max_pairs=25)
        assert group.dead() == []
    finally:
        group.stop()
    assert len(pairer.pairs) >= 25, (counters.snapshot(), dict(pairer.dropped))
    errors = pair_errors(pairer.pairs, (0.35, 0.0, 1.25))
    assert counters.get("poses_checkerboard") > 0
    assert 1.5 < math.degrees(float(np.sqrt(np.mean(errors**2)))) < 9.0  # sigma 5 deg, 25 samples
