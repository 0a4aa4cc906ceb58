"""``doanet acl``: a router config whose access control binds every identity to its own keys.

Each robot, fusion and client logs in as itself (a username and password, or the CN of its own certificate
from ``scripts/make-certs``). The rules let

* robot R publish DOAs and poses of its own sensors only, on its site only, declare the liveliness tokens
  of its own agents (``alive/pose-agent/R``, ``alive/doa-agent/{sensor}``) and answer their status
  queries (and read and write its SLAM stream ``slam/R``);
* fusion F read the site's DOAs, poses and liveliness, publish ``sources``, declare ``alive/fusion/F`` and
  its replica token ``alive/fusion-replica/{start}.F``, answer ``status/fusion/F`` (and, as a replica,
  read ``sources``);
* clients read: estimates, DOAs, poses, liveliness and status; they publish nothing.

Everything else is denied, so one robot's password or certificate cannot speak for another robot.
A declared publisher sends only once it has heard of a matching subscriber, so whoever publishes is also
told (egress) of the subscribers declared in its site (on ``doa/*``, ``sources``, ``**``, ...): that a
subscription exists is all it learns. Likewise queries on ``status/**`` reach every service, which may
answer only with its own status key. ``router_config`` is pure (a dict);
``main`` writes it as JSON (valid JSON5) to a file or stdout.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from doanet.common import keys
from doanet.common.config import ConfigError, ServiceConfig, require, setting

PUBLISH = ["put", "liveliness_token", "declare_queryable", "reply"]
READ_IN = ["declare_subscriber", "query", "liveliness_query", "declare_liveliness_subscriber"]
READ_OUT = ["put", "reply", "liveliness_token"]
LOOPBACK = {"usrpwd": "tcp/127.0.0.1:7447", "tls": "tls/127.0.0.1:7447"}


def _rule(rule_id: str, flows: list[str], messages: list[str], key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": flows, "messages": messages, "key_exprs": key_exprs}


def robot_rules(site: str, robot_id: str, sensors: tuple[str, ...]) -> list[dict[str, Any]]:
    """What robot ``robot_id`` may do: its sensors' streams, its agents' presence, its SLAM input."""
    data = [k for s in sensors for k in (keys.doa(site, s), keys.pose(site, s))]
    presence = [keys.alive(site, "pose-agent", robot_id), *(keys.alive(site, "doa-agent", s) for s in sensors)]
    status = [keys.status(site, "pose-agent", robot_id), *(keys.status(site, "doa-agent", s) for s in sensors)]
    slam = [keys.slam(site, robot_id)]
    p = f"robot {robot_id}"
    return [_rule(f"{p} publishes", ["ingress"], PUBLISH, data + presence + status),
            _rule(f"{p} hears of readers", ["egress"], ["declare_subscriber"], [f"{keys.ROOT}/{site}/**"]),
            _rule(f"{p} is asked", ["egress"], ["query"], [keys.status(site, "**")]),
            _rule(f"{p} slam", ["ingress", "egress"], ["put", "declare_subscriber"], slam)]


def fusion_rules(site: str, fusion_id: str) -> list[dict[str, Any]]:
    """What fusion ``fusion_id`` may do: read the site's input, publish estimates, be present, be asked."""
    inputs = [keys.doa(site), keys.pose(site)]
    alive = [keys.alive(site, "**")]
    own = [keys.alive(site, "fusion", fusion_id), f"{keys.alive(site, 'fusion-replica')[:-1]}$*.{fusion_id}",
           keys.status(site, "fusion", fusion_id)]
    p = f"fusion {fusion_id}"
    return [_rule(f"{p} reads", ["ingress"], ["declare_subscriber"], [*inputs, keys.sources(site)]),
            _rule(f"{p} receives", ["egress"], ["put"], [*inputs, keys.sources(site)]),
            _rule(f"{p} watches presence", ["ingress"], ["liveliness_query", "declare_liveliness_subscriber"], alive),
            _rule(f"{p} sees presence", ["egress"], ["liveliness_token", "reply"], alive),
            _rule(f"{p} publishes", ["ingress"], PUBLISH, [keys.sources(site), *own]),
            _rule(f"{p} hears of readers", ["egress"], ["declare_subscriber"], [f"{keys.ROOT}/{site}/**"]),
            _rule(f"{p} is asked", ["egress"], ["query"], [keys.status(site, "**")])]


def client_rules(site: str, client_id: str) -> list[dict[str, Any]]:
    """What client ``client_id`` may do: read everything of the site, publish nothing."""
    readable = [keys.sources(site), keys.doa(site), keys.pose(site), keys.alive(site, "**"),
                keys.status(site, "**")]
    p = f"client {client_id}"
    return [_rule(f"{p} reads", ["ingress"], READ_IN, readable), _rule(f"{p} receives", ["egress"], READ_OUT, readable)]


def router_config(site: str, robots: Mapping[str, tuple[str, ...]], fusions: tuple[str, ...],
                  clients: tuple[str, ...], auth: str, listen: tuple[str, ...] = (),
                  users_file: str = "/etc/doanet/users.txt", tls_dir: str = "/etc/doanet/tls") -> dict[str, Any]:
    """A whole router config: listen (loopback by default), authentication and the per-identity ACL."""
    identities: list[tuple[str, list[dict[str, Any]]]] = [
        *((r, robot_rules(site, r, s)) for r, s in sorted(robots.items())),
        *((f, fusion_rules(site, f)) for f in fusions), *((c, client_rules(site, c)) for c in clients)]
    names = [name for name, _ in identities]
    if len(set(names)) != len(names):
        raise ConfigError(f"identities must be distinct across robots, fusions and clients, got {names}")
    attribute = "usernames" if auth == "usrpwd" else "cert_common_names"
    rules = [rule for _, made in identities for rule in made]
    subjects = [{"id": name, attribute: [name]} for name in names]
    policies = [{"rules": [r["id"] for r in made], "subjects": [name]} for name, made in identities]
    if auth == "usrpwd":
        transport: dict[str, Any] = {"auth": {"usrpwd": {"dictionary_file": users_file}}}
    else:
        transport = {"link": {"tls": {"root_ca_certificate": f"{tls_dir}/ca.pem", "enable_mtls": True,
                                      "listen_private_key": f"{tls_dir}/router.key",
                                      "listen_certificate": f"{tls_dir}/router.pem"}}}
    return {"mode": "router", "listen": {"endpoints": list(listen or [LOOPBACK[auth]])},
            "scouting": {"multicast": {"enabled": False}}, "transport": transport,
            "access_control": {"enabled": True, "default_permission": "deny", "rules": rules,
                               "subjects": subjects, "policies": policies}}


@dataclass(frozen=True)
class AclConfig(ServiceConfig):
    scene: str = setting("", "scene file: its robots and their DOA sensors are the site's robots")
    robots: tuple[str, ...] = setting((), "a robot and its sensors, ROBOT=SENSOR[+SENSOR...] (repeatable)")
    fusions: tuple[str, ...] = setting(("fusion",), "fusion identities, one per replica (its --service-id)")
    clients: tuple[str, ...] = setting(("client",), "read-only client identities")
    auth: str = setting("usrpwd", "usrpwd (user = identity) or tls (certificate CN = identity, mutual TLS)")
    users_file: str = setting("/etc/doanet/users.txt", "usrpwd: the router's user:password dictionary file")
    tls_dir: str = setting("/etc/doanet/tls", "tls: the folder scripts/make-certs wrote")
    out: str = setting("-", "where to write the router config (- for stdout)")

    def validate(self) -> None:
        super().validate()
        require(self.auth in LOOPBACK, "auth", "must be usrpwd or tls")
        for item in self.robots:
            robot, _, sensors = item.partition("=")
            require(keys.is_valid_id(robot) and all(keys.is_valid_id(s) for s in sensors.split("+")), "robots",
                    f"{item!r} is not ROBOT=SENSOR[+SENSOR...] of valid ids")
        for name in (*self.fusions, *self.clients):
            require(keys.is_valid_id(name), "fusions/clients", f"{name!r} is not a valid id")

    def site_robots(self) -> dict[str, tuple[str, ...]]:
        from doanet.common.scene import load_scene  # only when run: the config stays light for --help

        robots = {r.robot_id: tuple(s.sensor_id for s in r.sensors) for r in load_scene(self.scene).robots} \
            if self.scene else {}
        for item in self.robots:
            robot, _, sensors = item.partition("=")
            robots[robot] = tuple(sensors.split("+"))
        return robots


def main(cfg: AclConfig) -> int:
    robots = cfg.site_robots()
    if not robots:
        raise ConfigError("config key 'robots': no robots (give --scene or --robots ROBOT=SENSOR)")
    conf = router_config(cfg.site, robots, cfg.fusions, cfg.clients, cfg.auth, cfg.listen, cfg.users_file,
                         cfg.tls_dir)
    text = json.dumps(conf, indent=2) + "\n"
    if cfg.out == "-":
        sys.stdout.write(text)
    else:
        Path(cfg.out).write_text(text)
    return 0

