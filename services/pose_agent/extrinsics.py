"""Fixed transforms from the measured frame (a camera, or a robot base) to each DOA sensor frame.

An extrinsic is ``T_ref_sensor``: it maps sensor-frame points into the reference frame whose pose a source
measures, so ``T_world_sensor = T_world_ref ∘ T_ref_sensor``. Specs are written as the arguments of ROS
``tf static_transform_publisher``: ``"x y z qx qy qz qw"`` or ``"x y z yaw pitch roll"`` (metres,
radians; yaw about z, then pitch about the new y, then roll about the new x), or a preset name.

The Kinect preset is appendix A.6.1's ``hark_to_rgb``: ``args="-0.0140 0 0 -0.5 0.5 -0.5 -0.5 /kinect_rgb
/hark"``, i.e. ``T_rgb_hark``, the HARK frame's pose in the RGB camera frame. Its rotation matrix has
columns (hark axes in camera coordinates) x = (0, 0, 1), y = (-1, 0, 0), z = (0, -1, 0). So:

* ``/kinect_rgb`` is the camera's *optical* frame (x right, y down, z forward) — exactly the frame
  ``solvePnP`` estimates, so a checkerboard pose plugs straight in;
* ``/hark`` is a REP-103 sensor frame (x forward along the optical axis, y left, z up): doanet's sensor
  frame, with azimuth 0 straight ahead and positive to the left, and the four microphones along its y axis
  (the optical x axis), as DESIGN.md says a linear array lies;
* its origin K_C is 0.0140 m along the camera's -x (to the camera's left in the image). Table 6.1 lists
  K_RGB at -0.0140 m from K_C along its own x axis, i.e. K_C at +0.0140 m: the two disagree in sign unless
  the table's x axis runs the other way. We use the transform the thesis' code ran with.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from doanet.common.geometry import Pose

HARK_TO_RGB = Pose((-0.0140, 0.0, 0.0), (-0.5, 0.5, -0.5, -0.5))  # T_kinect_rgb_hark (appendix A.6.1)
OPTICAL_TO_BODY = Pose((0.0, 0.0, 0.0), (-0.5, 0.5, -0.5, -0.5))  # a REP-103 frame at the camera centre
PRESETS: dict[str, Pose] = {
    "kinect": HARK_TO_RGB,
    "optical": OPTICAL_TO_BODY,
    "identity": Pose((0.0, 0.0, 0.0)),
}


def parse_extrinsic(spec: str) -> Pose:
    """``T_ref_sensor`` from a preset name or 7 / 6 numbers in ``static_transform_publisher`` order.

    Raises
    ------
    ValueError
        Unknown preset, wrong count, non-numbers, or a zero quaternion; the message shows what is accepted.
    """
    text = spec.strip()
    if text in PRESETS:
        return PRESETS[text]
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"extrinsic {spec!r} is neither a preset {sorted(PRESETS)} nor numbers "
                         f"'x y z qx qy qz qw' / 'x y z yaw pitch roll'") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"extrinsic {spec!r} has non-finite numbers")
    if len(values) == 7:
        quat = np.asarray(values[3:])
        if np.linalg.norm(quat) < 1e-6:
            raise ValueError(f"extrinsic {spec!r}: the quaternion is zero")
        rot = Rotation.from_quat(quat / np.linalg.norm(quat))
    elif len(values) == 6:
        rot = Rotation.from_euler("ZYX", values[3:])
    else:
        raise ValueError(f"extrinsic {spec!r} has {len(values)} numbers; use 7 (x y z qx qy qz qw) or "
                         f"6 (x y z yaw pitch roll), or a preset {sorted(PRESETS)}")
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot.as_matrix(), values[:3]
    return Pose.from_matrix(m)


def parse_extrinsics(sensor_ids: tuple[str, ...], default_spec: str, overrides: tuple[str, ...]) -> dict[str, Pose]:
    """``{sensor_id: T_ref_sensor}``: ``default_spec`` for every sensor, then ``"SENSOR=SPEC"`` overrides.

    An override may name a sensor that is not in ``sensor_ids``; it then adds that sensor.
    """
    default = parse_extrinsic(default_spec)
    out = dict.fromkeys(sensor_ids, default)
    for item in overrides:
        sensor, sep, spec = item.partition("=")
        if not sep or not sensor.strip():
            raise ValueError(f"extrinsic override {item!r} must be SENSOR=SPEC, e.g. kinect1=kinect or "
                             f"'mic2=0.1 0 0.3 0 0 0 1'")
        out[sensor.strip()] = parse_extrinsic(spec)
    return out
