"""The ``doanet`` command: one sub-command per service and client.

Nothing here imports a service: the top-level parser lists the commands by name, and only the chosen
command's light config module is imported to build its flags (so ``--help`` is quick); its service module
is imported when it runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from doanet.common.config import ConfigError, add_arguments, load_config
from doanet.common.extras import MissingExtra, missing_extra
from doanet.services.command import Command

_S = "doanet.services."
COMMANDS: tuple[Command, ...] = (
    Command("router", "run a zenoh router", _S + "router.config:RouterConfig", _S + "router.service:main"),
    Command("acl", "write a router config whose ACL binds each robot, fusion and client to its own keys",
            _S + "router.acl:AclConfig", _S + "router.acl:main"),
    Command("pose-agent", "publish the poses of one robot's DOA sensors",
            _S + "pose_agent.config:PoseAgentConfig", _S + "pose_agent.service:main"),
    Command("doa-agent", "publish the DOAs one microphone array hears",
            _S + "doa_agent.config:DoaAgentConfig", _S + "doa_agent.service:main"),
    Command("fusion", "fuse a site's DOAs and poses into source estimates",
            _S + "fusion.config:FusionConfig", _S + "fusion.service:main"),
    Command("watch", "print a site's source estimates as a live table",
            _S + "clients.config:WatchConfig", _S + "clients.watch:main"),
    Command("view", "draw a live top-down picture of a site into a PNG",
            _S + "clients.config:ViewConfig", _S + "clients.view:main"),
    Command("status", "show the liveliness and counters of a site's services",
            _S + "clients.config:StatusConfig", _S + "clients.status:main"),
    Command("demo", "run the multi-robot simulation on this machine",
            _S + "sim.config:DemoConfig", _S + "sim.demo:main"),
    Command("doa analyze", "analyse a recording offline: one JSON line of DoaFrame fields per block",
            _S + "doa_agent.config:AnalyzeConfig", _S + "doa_agent.analyze:main"),
    Command("record", "record a site's DOA and pose streams to an MCAP file",
            _S + "clients.config:RecordConfig", _S + "clients.record:main"),
    Command("replay", "play a recording back onto zenoh at recorded or faster speed",
            _S + "clients.config:ReplayConfig", _S + "clients.replay:main"),
    Command("pose analyze", "detect a checkerboard in one image and print the camera pose as JSON",
            _S + "pose_agent.config:PoseAnalyzeConfig", _S + "pose_agent.analyze:main"),
    Command("calibrate sigma", "measure a DOA sensor's sigma with a checkerboard and a speaker (thesis 6.2)",
            _S + "calibrate.config:SigmaConfig", _S + "calibrate.sigma:main"),
    Command("ros2", "bridge doanet and ROS 2 (rmw_zenoh): estimates, markers and tf out, a robot pose in",
            _S + "ros2.config:Ros2Config", _S + "ros2.service:main"),
    Command("foxglove", "serve a site live to Foxglove (WebSocket, 3-D scene and raw messages)",
            _S + "clients.config:FoxgloveConfig", _S + "clients.foxglove_live:main"),
)


class _Version(argparse.Action):
    """``--version``: the metadata is read only when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        import doanet

        print(f"doanet {doanet.__version__}")
        parser.exit()


def chosen(argv: Sequence[str]) -> Command | None:
    """The command the leading words of ``argv`` name (``fusion``, ``doa analyze``), if any."""
    words = [a for a in argv[:2] if not a.startswith("-")]
    for command in COMMANDS:
        n = len(command.name.split())
        if words[:n] == command.name.split():
            return command
    return None


def build_parser(selected: Command | None = None) -> argparse.ArgumentParser:
    """Every command by name; only ``selected`` gets its flags (so only its config module is imported).

    A name with a space (``doa analyze``) nests under its first word.
    """
    parser = argparse.ArgumentParser(prog="doanet", description="Robots that hear: DOA fusion over zenoh.")
    parser.add_argument("--version", action=_Version, help="show the installed version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction[argparse.ArgumentParser]] = {}
    for command in COMMANDS:
        head, _, tail = command.name.partition(" ")
        if tail:
            if head not in groups:
                group = sub.add_parser(head, help=f"{head} tools", description=f"{head} tools")
                groups[head] = group.add_subparsers(dest="tool", required=True, metavar="TOOL")
            p = groups[head].add_parser(tail, help=command.help, description=command.help)
        else:
            p = sub.add_parser(head, help=command.help, description=command.help)
        if command is selected:
            add_arguments(p, command.config())
        p.set_defaults(_command=command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(chosen(argv)).parse_args(argv)
    command: Command = args._command
    try:
        cfg = load_config(command.config(), args)
        return command.main()(cfg)
    except (ConfigError, MissingExtra) as exc:
        print(f"doanet {command.name}: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # an optional dependency imported late, e.g. matplotlib for a plot
        if (missing := missing_extra(exc)) is None:
            raise
        print(f"doanet {command.name}: {missing}", file=sys.stderr)
        return 2
    except Exception as exc:
        from doanet.common.zenoh_session import ZenohUnavailable  # here: it imports zenoh

        if not isinstance(exc, ZenohUnavailable):
            raise
        print(f"doanet {command.name}: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
