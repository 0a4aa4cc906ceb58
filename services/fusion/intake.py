"""Everything a sample passes before it reaches the fusion core: decoding, time bounds, sensor cap, clocks.

No zenoh: envelopes (payload, key, arrival time on the receiver's clock) are pushed in with plain calls.
Every check costs about what decoding a good message costs, and whatever fails is counted and dropped,
never stored:

* the payload decodes (the codec caps its size and detections) and its sensor id matches its key;
* its stamp is at most ``future`` ahead of, and ``max_age`` behind, the arrival time (DOAs and poses);
* its sensor is known or the site has room for it (``max_sensors``; silent sensors expire);
* a DOA frame keeps its ``max_detections`` strongest detections (association cost stays bounded);
* a DOA's sensor has a measured clock within bounds (``clocks.Clocks``), and its stamp, like its pose
  stamps, is corrected by the sensor's offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from doanet.common import keys
from doanet.common.codec import DecodeError, decode
from doanet.common.messages import DoaFrame, SensorPose
from doanet.services.fusion.clocks import Clocks, ClockSettings
from doanet.services.fusion.core import Fusion
from doanet.services.fusion.limits import SensorTable
from doanet.services.fusion.seq_watch import SeqWatch

if TYPE_CHECKING:  # the shell's envelope type; this handler never imports zenoh
    from doanet.services.runtime import Envelope

S = 1_000_000_000


@dataclass(frozen=True)
class IntakeSettings:
    """Bounds on input; times in ns. ``max_age_ns`` 0: no bound behind (replaying an old recording).

    ``max_detections``: the strongest detections of a frame kept for association, whose cost grows
    steeply with the detections per sensor (the DOA agent sends at most 2 by default).
    """

    future_ns: int = 1 * S
    max_age_ns: int = 300 * S
    max_sensors: int = 64
    max_detections: int = 4
    expiry_ns: int = 10 * S
    clocks: ClockSettings = field(default_factory=ClockSettings)


def decode_input(envelope: Envelope, key_id: str | None = None) -> DoaFrame | SensorPose:
    """The message of a ``doa`` or ``pose`` envelope; DecodeError if malformed or mislabelled.

    ``key_id``: the key's last chunk, when the caller has it already."""
    doa = envelope.tag == "doa"
    msg: DoaFrame | SensorPose = decode(envelope.payload, DoaFrame) if doa else decode(envelope.payload, SensorPose)
    if msg.sensor_id != (key_id if key_id is not None else keys.last_chunk(envelope.key)):
        raise DecodeError("key_mismatch", f"sensor_id {msg.sensor_id!r} on key {envelope.key}")
    return msg


class Intake:
    """Checks each envelope and feeds the fusion; ``expire`` forgets silent sensors."""

    def __init__(self, fusion: Fusion, settings: IntakeSettings | None = None) -> None:
        self.fusion = fusion
        self.settings = settings or IntakeSettings()
        self.counters = fusion.counters
        self.seqs: SeqWatch | None = None  # the service counts frames that never arrived (seq gaps)
        self.clocks = Clocks(self.settings.clocks)
        self.sensors = SensorTable(self.settings.max_sensors, self.settings.expiry_ns)

    def admit(self, key: str) -> str | None:
        """Why a sample on ``key`` is refused before decoding (None: it is not). Safe from zenoh's threads:
        it only reads the sensor table, so a flood of new ids costs a lookup per message."""
        return self._admit(keys.last_chunk(key))

    def _admit(self, key_id: str) -> str | None:
        if key_id not in self.sensors and len(self.sensors) >= self.settings.max_sensors:
            return "too_many_sensors"
        return None

    def handle(self, envelope: Envelope) -> None:
        self.counters.inc("received")
        try:
            key_id = keys.last_chunk(envelope.key)
            if (reason := self._admit(key_id)) is not None:  # the table may have filled since arrival
                raise DecodeError(reason, f"{len(self.sensors)} sensors known, the most allowed")
            msg = decode_input(envelope, key_id)
            if isinstance(msg, DoaFrame):  # arrived, even if refused below (clock probation, bounds)
                self.counters.inc("doas_arrived")
                if self.seqs is not None:
                    self.seqs.see(msg.sensor_id, msg.seq)
            self._check_time(msg, envelope.t_recv_ns)
            self.sensors.admit(msg.sensor_id, envelope.t_recv_ns)
            if isinstance(msg, DoaFrame):
                self._doa(msg, envelope.t_recv_ns)
            else:
                t_ns = self.clocks.correct(msg.sensor_id, msg.t_ns)
                self.fusion.on_pose(msg if t_ns == msg.t_ns else replace(msg, t_ns=t_ns))
        except DecodeError as exc:
            self.counters.reject(exc.reason, envelope.key, exc.detail)

    def expire(self, now_ns: int) -> list[str]:
        """Forget every sensor silent for ``expiry`` (receiver clock); returns their ids."""
        gone = self.sensors.expire(now_ns)
        for sensor_id in gone:
            self.clocks.forget(sensor_id)
            self.fusion.forget(sensor_id)
        self.counters.inc("sensors_expired", len(gone))
        return gone

    def status(self) -> dict[str, object]:
        return {"known_sensors": len(self.sensors), "clock_offset_ms": self.clocks.report_ms()}

    def _check_time(self, msg: DoaFrame | SensorPose, arrival_ns: int) -> None:
        ahead = msg.t_ns - arrival_ns
        if ahead > self.settings.future_ns:
            raise DecodeError("future_time", f"t_ns is {ahead / S:.3f} s ahead of its arrival")
        if self.settings.max_age_ns and -ahead > self.settings.max_age_ns:
            raise DecodeError("past_time", f"t_ns is {-ahead / S:.3f} s behind its arrival")

    def _doa(self, frame: DoaFrame, arrival_ns: int) -> None:
        self.clocks.observe(frame.sensor_id, frame.t_ns, arrival_ns)
        offset = self.clocks.offset_ns(frame.sensor_id)  # once per frame: verdict and correction both use it
        verdict = self.clocks.judge(offset)
        if verdict == "clock_probation":
            self.counters.inc("clock_probation")  # a new sensor's first frames: normal, not an error
            return
        if verdict != "ok":
            raise DecodeError(verdict, f"clock {(offset or 0) / S:+.3f} s off the site's; its DOAs are not used")
        detections = frame.detections
        if len(detections) > self.settings.max_detections:
            self.counters.inc("detections_trimmed", len(detections) - self.settings.max_detections)
            detections = tuple(sorted(detections, key=lambda d: (-d.power_db, -d.score))[:self.settings.max_detections])
        t_ns = self.clocks.shift(offset, frame.t_ns)
        if t_ns != frame.t_ns or detections is not frame.detections:  # a copy only when something changed
            frame = replace(frame, t_ns=t_ns, detections=detections)
        self.fusion.on_doa(frame, arrival_ns)
