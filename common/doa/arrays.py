"""Microphone array geometries in the sensor frame (REP 103: +x forward, +y left, +z up).

Every array is a :class:`MicArray`: mic positions in metres relative to the sensor-frame origin (the point a
``DoaFrame`` bearing starts from), what it can measure and its ambiguity. Mics are grouped into *coherent
groups*: mics within a group share one sample clock, so their phases may be compared; mics of different groups
(two USB devices) never are. Pure numpy, no I/O.

Kinect sign convention. Table 6.1 of the thesis lists the mics "over the x axis" of the Kinect RGB camera
(A = -0.115, B = 0.035, C = 0.075, D = 0.115 m around the centre K_C, with the RGB camera at -0.014 m).
Appendix A.6.1 gives the ``hark_to_rgb`` transform: the HARK (DOA) frame sits at x_rgb = -0.014 m and its
rotation (quaternion -0.5, 0.5, -0.5, -0.5) maps y_hark to -x_rgb, x_hark to z_rgb (forward) and z_hark to
-y_rgb (up). The HARK frame is therefore exactly our sensor frame, and since K_C lies at -0.014 along x_rgb
while the table puts the RGB camera at -0.014 from K_C, the table's axis is -x_rgb = +y_sensor. So the
table values are sensor-frame y coordinates: mic A at y = -0.115 m (the array's right, seen from behind),
B, C, D at y = 0.035, 0.075, 0.115 m (left). This is DESIGN.md's convention.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Ambiguity = Literal["none", "front_back", "mirror"]

#: Speed of sound used everywhere in doanet (dry air at about 20 degrees C), m/s.
SPEED_OF_SOUND_M_S = 343.0

KINECT_Y_M = (-0.115, 0.035, 0.075, 0.115)
RESPEAKER_4_RADIUS_M = 0.032
RESPEAKER_6_RADIUS_M = 0.0463
#: NAO v4 head microphones (front-left, front-right, rear-left, rear-right) in the head frame, metres,
#: as in Aldebaran's NAO H25 v4 hardware documentation (fig. 6.11 of the thesis shows their placement).
NAO_V4_MICS_M = (
    (0.0489, 0.0206, 0.0741),
    (0.0489, -0.0206, 0.0741),
    (-0.0195, 0.0606, 0.0331),
    (-0.0195, -0.0606, 0.0331),
)
#: Composite 3D sensor (section 6.3.3): vertical Kinect centred on the origin, horizontal one below it.
COMPOSITE_LOWER_KINECT_Z_M = -0.16


@dataclass(frozen=True, eq=False)
class MicArray:
    """A microphone array in its sensor frame.

    Attributes
    ----------
    name : str
        Identifier, e.g. ``"kinect"``.
    positions_m : ndarray, shape (n_mics, 3)
        Mic positions in the sensor frame, metres; row ``i`` is audio channel ``i``.
    measures_elevation : bool
        True when the geometry resolves elevation (mics not all on one line or one plane through the
        sources' plane).
    ambiguity : {"none", "front_back", "mirror"}
        ``front_back`` when all mics lie in the sensor y-z plane: azimuth ``a`` and ``pi - a`` are
        indistinguishable, so only the front half-plane ``[-pi/2, pi/2]`` is searched. ``mirror`` for any
        other planar array: a direction and its reflection in the mics' plane are indistinguishable; only
        the ``half_space`` side is searched and frames carry the plane's normal (:attr:`mirror_normal`).
    groups : tuple of tuple of int
        Coherent groups of channel indices (default: one group with every mic).
    half_space : tuple of 3 float, optional
        For a planar (or linear) array, whose response is mirror-symmetric about its plane: the unit normal
        ``h`` of the searched side; only directions ``u`` with ``u . h >= 0`` are reported. ``(1, 0, 0)`` for
        ``front_back`` arrays. None when the array has no mirror ambiguity (or gives azimuth only).
    """

    name: str
    positions_m: FloatArray
    measures_elevation: bool
    ambiguity: Ambiguity
    groups: tuple[tuple[int, ...], ...] = field(default=())
    half_space: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        pos = np.array(self.positions_m, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 2:
            raise ValueError(f"array {self.name!r}: positions_m must have shape (n_mics>=2, 3), got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError(f"array {self.name!r}: positions_m must be finite")
        if self.ambiguity not in ("none", "front_back", "mirror"):
            raise ValueError(f"array {self.name!r}: unknown ambiguity {self.ambiguity!r}")
        pos.setflags(write=False)
        object.__setattr__(self, "positions_m", pos)
        groups = self.groups or (tuple(range(pos.shape[0])),)
        flat = sorted(i for g in groups for i in g)
        if flat != list(range(pos.shape[0])) or any(len(g) < 2 for g in groups):
            raise ValueError(f"array {self.name!r}: groups must partition the mics into sets of >= 2")
        object.__setattr__(self, "groups", tuple(tuple(int(i) for i in g) for g in groups))
        if self.ambiguity == "mirror" and self.half_space is None:
            raise ValueError(f"array {self.name!r}: a 'mirror' array needs half_space (its plane's normal)")
        if self.ambiguity == "front_back" and self.half_space is None:
            object.__setattr__(self, "half_space", (1.0, 0.0, 0.0))
        if self.half_space is not None:
            h = np.asarray(self.half_space, dtype=float)
            if h.shape != (3,) or not np.isclose(np.linalg.norm(h), 1.0, atol=1e-6):
                raise ValueError(f"array {self.name!r}: half_space must be a unit 3-vector, got {self.half_space}")
            object.__setattr__(self, "half_space", (float(h[0]), float(h[1]), float(h[2])))

    @property
    def mirror_normal(self) -> tuple[float, float, float] | None:
        """The unit normal (sensor frame) of the plane a ``mirror`` array cannot see through, else None."""
        return self.half_space if self.ambiguity == "mirror" else None

    @property
    def n_mics(self) -> int:
        """Number of microphones (audio channels)."""
        return int(self.positions_m.shape[0])

    @property
    def aperture_m(self) -> float:
        """Largest distance between two mics of one coherent group, metres."""
        spans = [np.ptp(self.positions_m[list(g)], axis=0) for g in self.groups]
        return float(max(np.linalg.norm(s) for s in spans))


def kinect() -> MicArray:
    """Microsoft Kinect for Xbox 360: 4 mics on the sensor y axis (thesis Table 6.1), front/back ambiguous."""
    pos = np.array([[0.0, y, 0.0] for y in KINECT_Y_M])
    return MicArray("kinect", pos, measures_elevation=False, ambiguity="front_back")


def circular(name: str, n_mics: int, radius_m: float, first_azimuth_rad: float = 0.0) -> MicArray:
    """Uniform circular array in the sensor x-y plane; mic 0 at ``first_azimuth_rad``, counter-clockwise.

    A planar array cannot tell above from below its plane, so it reports azimuth only.
    """
    if n_mics < 3 or radius_m <= 0:
        raise ValueError("a circular array needs n_mics >= 3 and radius_m > 0")
    phi = first_azimuth_rad + 2.0 * np.pi * np.arange(n_mics) / n_mics
    pos = np.stack([radius_m * np.cos(phi), radius_m * np.sin(phi), np.zeros(n_mics)], axis=1)
    return MicArray(name, pos, measures_elevation=False, ambiguity="none")


def respeaker_4mic() -> MicArray:
    """ReSpeaker 4-mic array (USB v2.0 / Pi HAT): square, radius 32 mm, mic 0 on +x."""
    return circular("respeaker_4mic", 4, RESPEAKER_4_RADIUS_M)


def respeaker_6mic() -> MicArray:
    """ReSpeaker 6-mic circular array: radius 46.3 mm, mic 0 on +x."""
    return circular("respeaker_6mic", 6, RESPEAKER_6_RADIUS_M)


def _plane_normal_up(positions_m: FloatArray) -> tuple[float, float, float]:
    """Unit normal of the best-fit plane through the mics, oriented to the upper side (+z, else +x)."""
    _, _, vt = np.linalg.svd(positions_m - positions_m.mean(axis=0))
    n = vt[2] * (1.0 if (vt[2, 2], vt[2, 0]) >= (0.0, 0.0) else -1.0)
    return float(n[0]), float(n[1]), float(n[2])


def nao_v4() -> MicArray:
    """NAO v4 head (thesis fig. 6.11): azimuth and elevation, mirror-ambiguous about the head's mic plane.

    The two left/right symmetric mic pairs make the four mics coplanar, in a plane through the y axis tilted
    about 31 degrees up toward the back. Its response is mirror-symmetric about that plane, so only the upper
    side is searched: the rear horizon, the zenith and frontal elevations above ~31 degrees; a frontal source
    below that plane is reported at its mirror image. (Thesis section 6.3.3: the NAO's native localisation is
    ~15 degrees off, "especially with the elevation", for this reason.)
    """
    pos = np.array(NAO_V4_MICS_M)
    return MicArray("nao_v4", pos, measures_elevation=True, ambiguity="mirror", half_space=_plane_normal_up(pos))


def composite_3d() -> MicArray:
    """Thesis composite 3D sensor (section 6.3.3): two Kinects, one turned 90 degrees.

    The vertical Kinect (mics along z, channels 4-7) is centred on the common origin and gives elevation; the
    horizontal one (channels 0-3) sits below it and gives azimuth. They are two USB devices, hence two
    coherent groups: each is processed on its own and their spectra are combined on one direction grid.
    All mics lie in the y-z plane, so front and back remain ambiguous.
    """
    lower = [[0.0, y, COMPOSITE_LOWER_KINECT_Z_M] for y in KINECT_Y_M]
    vertical = [[0.0, 0.0, z] for z in KINECT_Y_M]
    return MicArray(
        "composite_3d", np.array(lower + vertical), measures_elevation=True, ambiguity="front_back",
        groups=((0, 1, 2, 3), (4, 5, 6, 7)),
    )


def custom(
    positions_m: ArrayLike, name: str = "custom", groups: Sequence[Sequence[int]] | None = None
) -> MicArray:
    """Array from a list of mic positions (n_mics, 3) in the sensor frame; capabilities are inferred.

    Non-coplanar mics measure azimuth and elevation. A planar array is mirror-ambiguous about its plane: in
    the x-y plane it gives azimuth only; in the y-z plane a front-half azimuth and elevation (``front_back``);
    in any other plane azimuth and elevation on the upper side of the plane (``half_space``). A linear array
    must lie along the sensor y axis (DESIGN.md) and gives a front-half azimuth; other lines raise
    ``ValueError``.
    """
    pos = np.asarray(positions_m, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 2:
        raise ValueError(f"custom array: positions_m must have shape (n_mics>=2, 3), got {pos.shape}")
    grp = tuple(tuple(g) for g in groups) if groups else ()
    _, sing, vt = np.linalg.svd(pos - pos.mean(axis=0))
    rank = int(np.sum(sing > 1e-6 * max(sing[0], 1e-12)))
    if rank == 3:
        return MicArray(name, pos, measures_elevation=True, ambiguity="none", groups=grp)
    if rank == 2 and abs(vt[2, 2]) > 0.999:
        return MicArray(name, pos, measures_elevation=False, ambiguity="none", groups=grp)
    if rank == 2 and abs(vt[2, 0]) > 0.999:
        return MicArray(name, pos, measures_elevation=True, ambiguity="front_back", groups=grp)
    if rank == 2:
        return MicArray(name, pos, True, "none", groups=grp, half_space=_plane_normal_up(pos))
    if rank == 1 and abs(vt[0, 1]) > 0.999:
        return MicArray(name, pos, measures_elevation=False, ambiguity="front_back", groups=grp)
    raise ValueError(f"custom array {name!r}: a linear array must lie along the sensor y axis")


ARRAYS: dict[str, Callable[[], MicArray]] = {
    "kinect": kinect,
    "respeaker_4mic": respeaker_4mic,
    "respeaker_6mic": respeaker_6mic,
    "nao_v4": nao_v4,
    "composite_3d": composite_3d,
}


def get_array(name: str) -> MicArray:
    """Built-in array by name (one of :data:`ARRAYS`); raises ``ValueError`` naming the choices."""
    try:
        return ARRAYS[name]()
    except KeyError:
        raise ValueError(f"unknown array {name!r}; choose one of {sorted(ARRAYS)} or give mic positions") from None
