"""The ``doanet`` command as a newcomer meets it: --version, quick --help with defaults, lazy imports, flags."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from doanet.common.config import load_config
from doanet.common.doa.arrays import ARRAYS
from doanet.common.localization import METHODS
from doanet.services import cli
from doanet.services.doa_agent import config as doa_config
from doanet.services.doa_agent.audio import AudioError, channel_map
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.fusion import config as fusion_config
from doanet.services.sim import demo
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec

HEAVY = ("numpy", "scipy", "zenoh", "cv2", "pyroomacoustics", "matplotlib", "mcap", "sounddevice")


def _doanet(*argv: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "doanet", *argv], capture_output=True, text=True,
                          timeout=timeout_s)


def test_version() -> None:
    out = _doanet("--version")
    assert out.returncode == 0 and out.stdout.startswith("doanet ")


def test_help_of_every_command_imports_no_service() -> None:
    """What --help imports, measured in one interpreter per command: no numpy, zenoh, OpenCV..."""
    probe = (
        "import sys, contextlib, io\n"
        "from doanet.services.cli import main\n"
        "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(sys.argv[1:] + ['--help'])\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    for command in ((), *(tuple(c.name.split()) for c in cli.COMMANDS)):
        out = subprocess.run([sys.executable, "-c", probe, *command], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == "[]", (command, out.stdout)


def test_help_shows_defaults() -> None:
    text = " ".join(_doanet("fusion", "--help").stdout.split())  # argparse wraps lines at the terminal width
    assert "(default: ml)" in text and "else tcp/127.0.0.1:7447" in text  # connect: the file's, else loopback


def test_light_copies_of_names_match_the_packages() -> None:
    """The config modules spell out method and array names (so --help imports nothing); they must agree."""
    assert fusion_config.METHODS == METHODS
    assert tuple(sorted(ARRAYS)) == doa_config.ARRAYS


@pytest.mark.parametrize("argv", [
    ("--channels", "0,1,2,3"), ("--channels", "0", "1", "2", "3"),
    ("--channels", "0", "--channels", "1,2", "--channels", "3"),
])
def test_list_flags_take_commas_spaces_and_repeats(argv: tuple[str, ...]) -> None:
    command = cli.chosen(["doa-agent"])
    assert command is not None
    args = cli.build_parser(command).parse_args(["doa-agent", "--source", "live", "--device", "x", *argv])
    assert load_config(DoaAgentConfig, args, env={}).channels == (0, 1, 2, 3)


def test_mic_positions_with_commas_as_the_readme_writes_them() -> None:
    args = cli.build_parser(cli.chosen(["doa-agent"])).parse_args(
        ["doa-agent", "--source", "live", "--device", "x", "--array", "custom", "--mic-positions-m=0,0.1,0,0,-0.1,0"])
    assert load_config(DoaAgentConfig, args, env={}).mic_positions_m == (0, 0.1, 0, 0, -0.1, 0)


@pytest.mark.parametrize(("argv", "expected"), [
    (("doa", "analyze", "x.wav", "--method", "foo"), "'method': 'foo': choose one of srp, music"),
    (("doa", "analyze", "x.wav", "--band", "300", "9000"), "above the Nyquist frequency 8000 Hz"),
    (("status", "--connect", "tcp/localhost"), "'tcp/localhost' has no port"),
    (("status", "--connect", "udpp/127.0.0.1:7447"), "protocol must be one of tcp, udp, tls"),
    (("status", "--connect", "tcp/127.0.0.1:70000"), "must be a number from 1 to 65535"),
    (("demo", "--dims", "3"), "3-D needs arrays that give elevation"),
])
def test_errors_are_one_line_naming_the_problem(argv: tuple[str, ...], expected: str) -> None:
    out = _doanet(*argv)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], out.stderr


def test_a_missing_extra_is_named_with_its_pip_install() -> None:
    """pyroomacoustics made unimportable (None in sys.modules) as if the 'sim' extra were not installed."""
    code = ("import sys; sys.modules['pyroomacoustics'] = None\n"
            "from doanet.services.cli import main\n"
            "sys.exit(main(['demo', '--duration-s', '1']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == ("doanet demo: this needs pyroomacoustics, which is not installed; it comes with "
                                  "the 'sim' extra: pip install 'doanet[sim]'")


def test_replay_of_a_file_that_is_not_mcap(tmp_path: Path) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not a recording")
    out = _doanet("replay", str(bad))
    assert out.returncode == 2 and "is not an MCAP recording" in out.stderr and len(out.stderr.splitlines()) == 1
    bad.write_bytes(b"")
    out = _doanet("replay", str(bad))
    assert out.returncode == 2 and "ends early (truncated?)" in out.stderr and "Traceback" not in out.stderr


def test_channel_map_errors_name_the_channel() -> None:
    with pytest.raises(AudioError, match=r"channel 7 of the channel map 0,1,2,7 does not exist: 'x.wav' has 4 "
                                         r"channels, numbered 0 to 3"):
        channel_map([0, 1, 2, 7], 4, 4, "'x.wav'")
    with pytest.raises(AudioError, match=r"the array has 4 mics but the channel map lists 2 channels \(0,1\)"):
        channel_map([0, 1], 4, 4, "'x.wav'")


def test_demo_prints_why_a_child_exited(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    group = ProcessGroup(tmp_path)
    try:
        group.start(ProcessSpec("fusion", ("fusion",), {"DOANET_DIMS": "7"}))
        assert not demo._supervise(group, tmp_path, lambda: False)
    finally:
        group.stop()
    err = capsys.readouterr().err
    assert "demo: fusion exited early" in err and "config key 'dims': must be 2 or 3" in err


def test_a_robot_needs_no_extra() -> None:
    """The agents, the fusion and the router import with every optional dependency made unimportable."""
    code = ("import sys\n"
            "for name in ('pyroomacoustics', 'matplotlib', 'mcap', 'rosbags', 'xxhash'):\n"
            "    sys.modules[name] = None\n"
            "import doanet.services.doa_agent.service, doanet.services.pose_agent.service\n"
            "import doanet.services.fusion.service, doanet.services.router.service, doanet.services.clients.watch\n"
            "from doanet.services.cli import main\n"
            "sys.exit(main(['doa-agent', '--source', 'sim', '--scene', 'deploy/scenes/default.toml',\n"
            "               '--sensor-id', 'kinect-sw']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr  # only the simulated source asks for its extra, at start-up
    assert out.stderr.strip().endswith("pip install 'doanet[sim]'") and len(out.stderr.splitlines()) == 1
