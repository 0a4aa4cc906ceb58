"""The ``doanet`` command: one sub-command per service and client."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from doanet.common.config import ConfigError, add_arguments, load_config
from doanet.common.zenoh_session import ZenohUnavailable
from doanet.services.calibrate import sigma as calibrate_sigma
from doanet.services.clients import record, replay, status, view, watch
from doanet.services.command import Command
from doanet.services.doa_agent import analyze as doa_analyze
from doanet.services.doa_agent import service as doa_agent
from doanet.services.fusion import service as fusion
from doanet.services.pose_agent import analyze as pose_analyze
from doanet.services.pose_agent import service as pose_agent
from doanet.services.router import acl
from doanet.services.router import service as router
from doanet.services.sim import demo

COMMANDS: tuple[Command, ...] = (
    router.COMMAND, pose_agent.COMMAND, doa_agent.COMMAND, fusion.COMMAND, watch.COMMAND, view.COMMAND,
    status.COMMAND, demo.COMMAND, doa_analyze.COMMAND, record.COMMAND, replay.COMMAND,
    pose_analyze.COMMAND, calibrate_sigma.COMMAND, acl.COMMAND,
)


def build_parser() -> argparse.ArgumentParser:
    """One sub-command per ``Command``; a name with a space (``doa analyze``) nests under its first word."""
    parser = argparse.ArgumentParser(prog="doanet", description="Robots that hear: DOA fusion over zenoh.")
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
        add_arguments(p, command.config)
        p.set_defaults(_command=command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    command: Command = args._command
    try:
        cfg = load_config(command.config, args)
        return command.main(cfg)
    except ConfigError as exc:
        print(f"doanet {command.name}: {exc}", file=sys.stderr)
        return 2
    except ZenohUnavailable as exc:
        print(f"doanet {command.name}: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
