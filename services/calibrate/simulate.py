"""The section-6.2 experiment in simulation, in one process: a cart moves a Kinect around a board with a speaker.

At each stop the cart's true sensor pose gives (1) the camera image of the board, rendered and detected by
the pose agent's real checkerboard code (``CheckerboardSource`` over ``SimFrames``), and (2) the DOA of the
speaker: from the geometric ``bearings`` simulator of the doa-agent with a known sigma, or, with ``rt60_s``,
from the Kinect's four microphones simulated in a reverberant room around the setup (a noise burst from the speaker) and
run through the doa-agent's pipeline (:class:`common.doa.DoaProcessor`), so the sigma measured is the one
the audio path really has. The pairs then go through the same pairing and eq. 6.1 as recorded or live data,
and the true spread of the DOAs is returned alongside, to check the reported sigma against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from doanet.common.acoustics import Room, SimSource, make_signal, simulate_array
from doanet.common.calibration import plane_normal_error
from doanet.common.doa import DoaProcessor, get_array
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose
from doanet.common.scene import RobotSpec, Scene, SensorSpec, SourceSpec, Trajectory, Waypoint
from doanet.services.calibrate.config import SENSOR_ID
from doanet.services.calibrate.pairs import Pair, Pairer
from doanet.services.doa_agent.bearings import BearingSimulator
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_source import CheckerboardSource
from doanet.services.pose_agent.camera import CameraModel, kinect_rgb_camera
from doanet.services.pose_agent.extrinsics import HARK_TO_RGB
from doanet.services.pose_agent.frames import SimFrames
from doanet.services.pose_agent.render import RenderNoise

STEP_NS = 100_000_000  # one stop of the cart every 0.1 s of simulated time
BURST_S, RECORD_S, ONSET_S = 0.3, 0.5, 0.1  # audio: a noise burst, recorded from before its start
ROOM_MARGIN_M = 1.0  # audio: walls this far beyond the speaker and every stop


@dataclass(frozen=True)
class SimSetup:
    """The simulated experiment. Angles in degrees, distances in metres."""

    board: Board
    T_world_board: Pose
    speaker_world_m: tuple[float, float, float]
    sigma_deg: float = 5.0
    n_stops: int = 400
    seed: int = 0
    distance_m: tuple[float, float] = (1.2, 3.0)
    around_deg: float = 45.0  # cart positions within this angle of the board's normal
    azimuth_deg: float = 15.0  # speaker azimuths in the sensor frame within +-this (the camera must see the board)
    height_m: tuple[float, float] = (-0.25, 0.05)  # sensor height relative to the speaker
    camera: CameraModel = field(default_factory=kinect_rgb_camera)
    T_cam_sensor: Pose = HARK_TO_RGB
    noise: RenderNoise = field(default_factory=RenderNoise)
    rt60_s: float | None = None  # None: the bearings simulator (sigma_deg); else audio in a room of this RT60
    room_height_m: float = 3.0  # audio: floor at z = 0
    snr_db: float = 25.0  # audio: burst over sensor noise at the mics


@dataclass(frozen=True)
class SimResult:
    pairs: list[Pair]
    true_errors_rad: np.ndarray  # simulated DOA minus the truth from the true pose, for every paired stop
    stops: int
    boards_found: int


def cart_stops(setup: SimSetup, rng: np.random.Generator) -> list[Pose]:
    """True ``T_world_sensor`` of every stop: in front of the board, looking roughly at the speaker."""
    facing = setup.T_world_board.rotation.apply([0.0, 0.0, -1.0])
    face_yaw = math.atan2(facing[1], facing[0])
    spk = np.asarray(setup.speaker_world_m)
    stops = []
    for _ in range(setup.n_stops):
        d = rng.uniform(*setup.distance_m)
        around = face_yaw + math.radians(rng.uniform(-setup.around_deg, setup.around_deg))
        x, y = spk[0] + d * math.cos(around), spk[1] + d * math.sin(around)
        to_speaker = math.atan2(spk[1] - y, spk[0] - x)
        yaw = to_speaker - math.radians(rng.uniform(-setup.azimuth_deg, setup.azimuth_deg))
        stops.append(Pose.from_xy_yaw(x, y, yaw, spk[2] + rng.uniform(*setup.height_m)))
    return stops


def stops_scene(stops: list[Pose], speaker_world_m: tuple[float, float, float], sigma_rad: float) -> Scene:
    """A scene whose cart is at stop k at scene time k * 0.1 s, with one always-sounding speaker."""
    waypoints = tuple(Waypoint(k * STEP_NS / 1e9, p.position_m, p.yaw_rad) for k, p in enumerate(stops))
    cart = RobotSpec("cart", Trajectory(waypoints), (SensorSpec(SENSOR_ID, "kinect", sigma_rad, Pose((0, 0, 0))),))
    speaker = SourceSpec("speaker", Trajectory((Waypoint(0.0, speaker_world_m),)), ())
    return Scene("calibration", (20.0, 20.0, 5.0), (len(stops) + 1) * STEP_NS / 1e9, 0.0, (speaker,), (cart,))


class RoomDoa:
    """DOAs of the speaker heard at each stop through the Kinect's simulated microphones and the DOA pipeline.

    The shoebox spans the speaker and every stop with :data:`ROOM_MARGIN_M` to spare (floor at z = 0) and has
    the setup's RT60 and height; each stop records :data:`RECORD_S` of a fresh noise burst and analyses it as
    one block.
    """

    def __init__(self, setup: SimSetup, rt60_s: float, stops: list[Pose], seed: int) -> None:
        points = np.vstack([np.asarray(setup.speaker_world_m, float)] + [p.position_m for p in stops])
        self._origin = np.append(points[:, :2].min(axis=0) - ROOM_MARGIN_M, 0.0)
        size = points[:, :2].max(axis=0) + ROOM_MARGIN_M - self._origin[:2]
        self.room = Room((float(size[0]), float(size[1]), setup.room_height_m), rt60_s)
        sx, sy, sz = (float(v) for v in np.asarray(setup.speaker_world_m) - self._origin)
        self._speaker = (sx, sy, sz)
        self._array = get_array("kinect")
        self._processor = DoaProcessor(self._array)
        self._snr_db = setup.snr_db
        self._rng = np.random.default_rng(seed)

    def detect(self, pose: Pose) -> tuple[Detection, ...]:
        burst = SimSource(self._speaker, make_signal("noise", 16000, BURST_S, self._rng), ONSET_S)
        x = simulate_array(self.room, self._array.positions_m, np.asarray(pose.position_m) - self._origin,
                           pose.orientation_xyzw, [burst], RECORD_S, snr_db=self._snr_db, rng=self._rng)
        found = self._processor.analyze(0.5 * x / np.abs(x).max()).detections
        return tuple(Detection(d.azimuth_rad, d.elevation_rad, d.power_db, d.score) for d in found)


def simulate(setup: SimSetup) -> SimResult:
    """Run every stop through the real detector, the bearings simulator (or the room and the DOA pipeline)
    and the pairer."""
    rng = np.random.default_rng(setup.seed)
    stops = cart_stops(setup, rng)
    sigma = math.radians(setup.sigma_deg)
    scene = stops_scene(stops, setup.speaker_world_m, sigma)
    T_sensor_cam = setup.T_cam_sensor.inverse()
    frames = SimFrames(setup.board, setup.camera, setup.T_world_board,
                       lambda t: scene.sensor_pose(SENSOR_ID, t).compose(T_sensor_cam), setup.noise,
                       seed=setup.seed + 1)
    source = CheckerboardSource(frames, setup.board, setup.camera, setup.T_world_board,
                                {SENSOR_ID: setup.T_cam_sensor})
    bearings = BearingSimulator(scene, SENSOR_ID, sigma_rad=sigma, seed=setup.seed + 2)
    room = RoomDoa(setup, setup.rt60_s, stops, setup.seed + 2) if setup.rt60_s is not None else None
    pairer = Pairer(SENSOR_ID, max_gap_ns=STEP_NS // 2)
    truth: dict[int, float] = {}
    found = 0
    for k, true_pose in enumerate(stops):
        t_ns = k * STEP_NS
        measured = source.poses(t_ns)
        found += bool(measured)
        for m in measured:
            pairer.add_pose(SensorPose(m.sensor_id, k, t_ns, m.pose.position_m, m.pose.orientation_xyzw))
        detections = room.detect(true_pose) if room is not None else bearings.detect(t_ns)
        pairer.add_doa(DoaFrame(SENSOR_ID, k, t_ns, detections, sigma))
        if detections:
            speaker = true_pose.inverse().transform_points(setup.speaker_world_m)
            truth[t_ns] = float(plane_normal_error([detections[0].azimuth_rad], [speaker])[0])
    pairer.finish()
    true_errors = np.array([truth[p.t_ns] for p in pairer.pairs])
    return SimResult(pairer.pairs, true_errors, len(stops), found)
