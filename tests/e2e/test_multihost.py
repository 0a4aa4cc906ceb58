"""A site on two hosts: robots behind one router, the fusion behind another, a bad link between them.

Each side is a network namespace made here (root needed): ``rob`` holds router A, the pose and DOA
agents; ``srv`` holds router B and the fusion. The routers mesh only through a ``LinkProxy`` on the host,
which delays, stalls, drops and finally cuts the link for a while. The test's own sessions sit on the
host: one at router A (a lossless tap on what the robots publish, and their status), one at router B
(the estimates and the fusion's status). Checked: estimates come through the bad link, resume within 2 s
of the cut link's return, and every DOA the robots published is either received by the fusion or
counted by it as missed (seq gaps), the missed ones no more than the outages explain.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from doanet.common import keys
from doanet.common.codec import decode
from doanet.common.messages import DoaFrame, SourceEstimates
from doanet.common.scene import load_scene
from doanet.services.sim.launcher import ProcessSpec, reap, scene_graph, wait_for_port
from doanet.services.tools.link_proxy import LinkProxy
from tests.conftest import zenoh_config
from tests.e2e.test_failover import _scene

pytestmark = pytest.mark.e2e
RATE_HZ = 10.0
CUT_S = 4.0


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


class Namespaces:
    """Two namespaces, each joined to the host by a veth pair on its own /30; no route between them."""

    def __init__(self) -> None:
        tag = os.getpid() % 100_000
        base = f"10.{60 + tag % 50}.{tag // 50 % 250}"
        self.names = {"rob": f"doanet-rob-{tag}", "srv": f"doanet-srv-{tag}"}
        self.host = {"rob": f"{base}.1", "srv": f"{base}.5"}
        self.inside = {"rob": f"{base}.2", "srv": f"{base}.6"}
        self._links = {"rob": f"dnr{tag}", "srv": f"dns{tag}"}

    def create(self) -> None:
        for side, ns in self.names.items():
            link = self._links[side]
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("link", "add", link, "type", "veth", "peer", "name", link + "p", "netns", ns)
            _ip("addr", "add", f"{self.host[side]}/30", "dev", link)
            _ip("link", "set", link, "up")
            _ip("-n", ns, "addr", "add", f"{self.inside[side]}/30", "dev", link + "p")
            _ip("-n", ns, "link", "set", link + "p", "up")

    def delete(self) -> None:
        for ns in self.names.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)  # takes its veth along


@pytest.fixture
def namespaces() -> Iterator[Namespaces]:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 to make network namespaces")
    ns = Namespaces()
    try:
        ns.create()
    except (subprocess.CalledProcessError, OSError) as exc:
        ns.delete()
        pytest.skip(f"this kernel or container cannot make network namespaces: {exc}")
    yield ns
    ns.delete()


class Processes:
    """``doanet`` sub-commands started inside a namespace; stopped with SIGTERM, then SIGKILL."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, ns: str, spec: ProcessSpec) -> None:
        env = {k: v for k, v in os.environ.items() if not k.startswith("DOANET_")}
        env |= {**spec.env, "PYTHONUNBUFFERED": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        with open(self.log_dir / f"{spec.name}.log", "wb") as log:
            self.procs[spec.name] = subprocess.Popen(
                ["ip", "netns", "exec", ns, sys.executable, "-m", "doanet", *spec.command], env=env, stdout=log,
                stderr=subprocess.STDOUT, start_new_session=True)

    def signal(self, prefix: str, signum: int) -> None:
        for name, p in self.procs.items():
            if name.startswith(prefix) and p.poll() is None:
                os.killpg(p.pid, signum)

    def stop(self) -> None:
        self.signal("", signal.SIGTERM)
        reap(self.procs.values(), 5.0)


def _status(session: zenoh.Session, role: str, service_id: str = "*") -> list[dict[str, Any]]:
    return [json.loads(r.ok.payload.to_bytes()) for r in session.get(keys.status("lab", role, service_id),
                                                                     timeout=3.0) if r.ok is not None]


class Estimates:
    def __init__(self, session: zenoh.Session) -> None:
        self.q: queue.Queue[tuple[float, SourceEstimates]] = queue.Queue()
        self.items: list[tuple[float, SourceEstimates]] = []
        self._sub = session.declare_subscriber(keys.sources("lab"), lambda s: self.q.put(
            (time.monotonic(), decode(s.payload.to_bytes(), SourceEstimates))))

    def during(self, t_end: float) -> list[tuple[float, SourceEstimates]]:
        """Every estimate arriving from now until ``t_end`` (monotonic)."""
        got = []
        while (left := t_end - time.monotonic()) > 0:
            try:
                got.append(self.q.get(timeout=min(left, 0.1)))
            except queue.Empty:
                pass
        self.items += got
        return got

    def first_after(self, t: float, t_ns: int, timeout_s: float) -> float:
        """Arrival (monotonic) of the first estimate arriving after ``t`` of a capture after ``t_ns``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                arrival, est = self.q.get(timeout=0.1)
            except queue.Empty:
                continue
            self.items.append((arrival, est))
            if arrival > t and est.t_ns > t_ns:
                return arrival
        raise AssertionError(f"no estimate within {timeout_s} s; {len(self.items)} so far")


def test_estimates_cross_a_bad_link_and_every_doa_is_accounted_for(namespaces: Namespaces, tmp_path: Path) -> None:
    ns = namespaces
    proxy = LinkProxy(ns.inside["srv"], 7447, listen_host=ns.host["rob"], seed=3).start()
    procs = Processes(tmp_path / "logs")
    scene_file = _scene(tmp_path)
    try:
        procs.start(ns.names["srv"], ProcessSpec("router-b", ("router", "--listen", "tcp/127.0.0.1:7447",
                                                              "--listen", f"tcp/{ns.inside['srv']}:7447")))
        procs.start(ns.names["rob"], ProcessSpec("router-a", (
            "router", "--listen", "tcp/127.0.0.1:7447", "--listen", f"tcp/{ns.inside['rob']}:7447",
            "--connect", f"tcp/{ns.host['rob']}:{proxy.port}")))
        specs = scene_graph(load_scene(scene_file), str(scene_file), "lab", "tcp/127.0.0.1:7447", time.time_ns(),
                            {"doa-agent": {"DOANET_RATE_HZ": str(RATE_HZ)}}, doa_source="bearings")
        procs.start(ns.names["srv"], specs[-1])
        wait_for_port(7447, 60.0, host=ns.inside["rob"])
        wait_for_port(7447, 60.0, host=ns.inside["srv"])
        with zenoh.open(zenoh_config("client", connect=f"tcp/{ns.inside['rob']}:7447")) as robots, \
                zenoh.open(zenoh_config("client", connect=f"tcp/{ns.inside['srv']}:7447")) as server:
            tap: dict[str, list[int]] = {}
            robots.declare_subscriber(keys.doa("lab"), lambda s: tap.setdefault(
                keys.last_chunk(str(s.key_expr)), []).append(decode(s.payload.to_bytes(), DoaFrame).seq))
            estimates = Estimates(server)
            deadline = time.monotonic() + 60.0
            while not _status(robots, "fusion"):  # the fusion is heard on the robots' side: the mesh is up
                assert time.monotonic() < deadline, "the fusion never appeared across the link"
            for spec in specs[:-1]:
                procs.start(ns.names["rob"], spec)
            estimates.first_after(0.0, 0, 60.0)

            proxy.impair(delay_s=0.05, stall_p=0.02, stall_s=0.3)  # a slow, lossy link
            bad = time.monotonic()
            proxy.drop()
            estimates.first_after(bad + 0.5, 0, 10.0)
            slow = estimates.during(time.monotonic() + 4.0)  # the link stays bad this long
            assert len(slow) >= 4.0 * RATE_HZ / 3, f"only {len(slow)} estimates in 4 s over the bad link"

            proxy.impair(delay_s=0.0, stall_p=0.0)
            proxy.cut()
            cut_ns = time.time_ns()
            during_cut = estimates.during(time.monotonic() + CUT_S)  # the outage
            assert not [e for _, e in during_cut if e.t_ns > cut_ns + 500_000_000], "estimates through a cut link"
            proxy.restore()
            back, back_ns = time.monotonic(), time.time_ns()
            resumed = estimates.first_after(back, back_ns, 15.0) - back
            print(f"estimates resumed {resumed:.2f} s after the link came back; proxy {proxy.stats}")
            assert resumed < 2.0

            agents = {s["id"]: s["frames"] for s in _status(robots, "doa-agent")}
            procs.signal("doa-", signal.SIGTERM)
            deadline = time.monotonic() + 20.0
            while True:  # the fusion has heard the last frame of every agent
                [fusion] = _status(server, "fusion")
                seq = fusion["seq"]
                if all(s in seq and seq[s]["last_seq"] == max(v) for s, v in tap.items()):
                    break
                assert time.monotonic() < deadline, f"fusion {seq} vs robots {({s: max(v) for s, v in tap.items()})}"
            for sensor, seqs in tap.items():
                assert seqs == list(range(1, len(seqs) + 1)), "the robots' own router lost nothing"
                published, got = len(seqs), seq[sensor]
                assert published == got["received"] + got["missed"], (sensor, published, got)
                assert agents[sensor] <= published <= agents[sensor] + 3 * RATE_HZ, (agents, published)
            missed = sum(v["missed"] for v in seq.values())
            assert fusion["doas_missed"] == missed
            # The cut lost its frames, and nothing else was lost beyond what the drop and reconnections explain.
            assert len(tap) * RATE_HZ * (CUT_S - 1.5) <= missed <= len(tap) * RATE_HZ * (CUT_S + 4.0), missed
            print(f"published {sum(map(len, tap.values()))} = received "
                  f"{sum(v['received'] for v in seq.values())} + missed {missed}")
    finally:
        procs.stop()
        proxy.stop()
        for log in sorted((tmp_path / "logs").glob("*.log")):
            print(f"--- {log.name}\n{log.read_text()[-1500:]}")
