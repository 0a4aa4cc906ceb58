import threading
from pathlib import Path

import cv2
import numpy as np
import zenoh

from doanet.common import keys
from doanet.common.codec import encode
from doanet.common.config import load_config
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimate, SourceEstimates
from doanet.services.clients import view
from doanet.services.clients.map_render import BG, ESTIMATE, RAY, ROOM, SENSOR, TRUTH, MapCanvas, SiteState, render
from tests.conftest import zenoh_config

POSE = Pose.from_xy_yaw(1.0, 1.0, 0.0, 1.0)
SENSOR_POSE = SensorPose("k1", 1, 10, POSE.position_m, POSE.orientation_xyzw)
EST = SourceEstimates("lab", 1, 10, 2, "ml", (SourceEstimate(0, (3.0, 2.0, 1.0), (0.01, 0, 0, 0, 0.04, 0, 0, 0, 0),
                                                             ("k1",), 1, 0.0, 1.0),))


def test_render_puts_sensors_and_estimates_where_they_are() -> None:
    canvas = MapCanvas((6.0, 5.0), px_per_m=50)
    state = SiteState(poses={"k1": SENSOR_POSE}, doas={"k1": DoaFrame("k1", 1, 10, (Detection(0.4),), 0.1)})
    state.add_estimates(EST)
    img = render(state, canvas)
    assert img.shape == (canvas.height, canvas.width, 3)
    x, y = canvas.px(3.0, 2.0)
    assert tuple(img[y, x]) == ESTIMATE
    x, y = canvas.px(1.0, 1.0)
    assert tuple(img[y, x]) == SENSOR
    assert canvas.px(0.0, 0.0)[1] > canvas.px(0.0, 1.0)[1]  # world y points up in the picture


def test_view_writes_a_png_from_live_messages(tmp_path: Path, router_endpoint: str, client: zenoh.Session) -> None:
    out = tmp_path / "site.png"
    cfg = load_config(view.ViewConfig, env={"DOANET_CONNECT": router_endpoint, "DOANET_OUT": str(out),
                                            "DOANET_FPS": "30", "DOANET_DURATION_S": "20"})
    stop = threading.Event()
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        worker = threading.Thread(target=view.run, args=(session, cfg, stop))
        worker.start()
        deadline = 200
        while not out.exists() and deadline:
            client.put(keys.pose("lab", "k1"), encode(SENSOR_POSE))
            client.put(keys.sources("lab"), encode(EST))
            stop.wait(0.05)
            deadline -= 1
        stop.set()
        worker.join(5)
    img = cv2.imread(str(out))
    assert img is not None and img.shape[2] == 3
    assert np.any(np.all(img == ESTIMATE, axis=2))


def test_render_draws_axes_a_legend_and_a_one_metre_scale_bar() -> None:
    canvas = MapCanvas((6.0, 5.0), px_per_m=50)
    img = render(SiteState(), canvas)  # nothing heard yet: the decorations alone
    strip = img[:, canvas.map_width:]
    for colour in (SENSOR, ESTIMATE, TRUTH, RAY):  # each legend entry's symbol is drawn in its own colour
        assert np.any(np.all(strip == colour, axis=2)), colour
    bar_rows = [r for r in range(canvas.height) if np.count_nonzero(np.all(strip[r] == ROOM, axis=1)) > 40]
    bar = np.flatnonzero(np.all(strip[bar_rows[0]] == ROOM, axis=1))
    assert abs(bar[-1] - bar[0] - 50) <= 2  # 1 m at 50 px/m (the 2 px thick line reaches 1 px past each end)
    x0, y0 = canvas.px(0.0, 0.0)
    assert np.any(img[y0 + 1:y0 + 7, x0] != BG)  # a tick below x = 0
    x5, _ = canvas.px(5.0, 0.0)
    assert np.any(img[y0 + 8:y0 + 20, x5 - 6:x5 + 8] != BG)  # the label "5" under x = 5 m
