import argparse
from dataclasses import dataclass
from pathlib import Path

import pytest

from doanet.common.config import ConfigError, ServiceConfig, add_arguments, load_config, require, setting


@dataclass(frozen=True)
class DemoSettings(ServiceConfig):
    rate_hz: float = setting(10.0, "rate")
    count: int = setting(3, "count")
    verbose: bool = setting(False, "verbose")
    names: tuple[str, ...] = setting(("a",), "names")

    def validate(self) -> None:
        super().validate()
        require(self.rate_hz > 0, "rate_hz", "must be > 0")


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser, DemoSettings)
    return parser.parse_args(list(argv))


def test_defaults() -> None:
    cfg = load_config(DemoSettings, _args(), env={})
    assert cfg.rate_hz == 10.0 and cfg.site == "lab" and cfg.connect == ()


def test_layers_file_then_env_then_flags(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text('rate_hz = 5\ncount = 4\nsite = "from-file"\nnames = ["x", "y"]\n')
    env = {"DOANET_COUNT": "6", "DOANET_SITE": "from-env", "DOANET_VERBOSE": "yes"}
    cfg = load_config(DemoSettings, _args("--config", str(f), "--site", "from-flag", "--connect", "tcp/h:1",
                                          "--connect", "tcp/h:2"), env=env)
    assert cfg.rate_hz == 5.0  # file only
    assert cfg.count == 6  # env over file
    assert cfg.site == "from-flag"  # flag over env
    assert cfg.verbose is True and cfg.names == ("x", "y")
    assert cfg.connect == ("tcp/h:1", "tcp/h:2")


def test_env_lists_are_comma_separated() -> None:
    cfg = load_config(DemoSettings, _args(), env={"DOANET_CONNECT": "tcp/a:1,tcp/b:2"})
    assert cfg.connect == ("tcp/a:1", "tcp/b:2")


@pytest.mark.parametrize("env,key", [
    ({"DOANET_RATE_HZ": "fast"}, "rate_hz"),
    ({"DOANET_RATE_HZ": "-1"}, "rate_hz"),
    ({"DOANET_COUNT": "2.5"}, "count"),
    ({"DOANET_VERBOSE": "maybe"}, "verbose"),
    ({"DOANET_SITE": "a/b"}, "site"),
    ({"DOANET_MODE": "server"}, "mode"),
    ({"DOANET_CONNECT": "localhost"}, "connect"),
    ({"DOANET_ZENOH_CONFIG": "/no/such.json5"}, "zenoh_config"),
])
def test_bad_values_name_the_key(env: dict[str, str], key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        load_config(DemoSettings, _args(), env=env)


def test_unknown_file_key_is_named(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("rate_hz = 5\nrtae_hz = 6\n")
    with pytest.raises(ConfigError, match="rtae_hz"):
        load_config(DemoSettings, _args("--config", str(f)), env={})


def test_bad_toml_and_missing_file(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("rate_hz = = 5\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(DemoSettings, _args("--config", str(f)), env={})
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(DemoSettings, _args("--config", str(tmp_path / "none.toml")), env={})


@dataclass(frozen=True)
class ToolSettings(ServiceConfig):
    path: str = setting("", "input file", positional=True)
    files: tuple[str, ...] = setting((), "more files", positional=True)


def test_positional_settings() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser, ToolSettings)
    cfg = load_config(ToolSettings, parser.parse_args(["in.wav", "a", "b", "--site", "x"]), env={})
    assert cfg.path == "in.wav" and cfg.files == ("a", "b") and cfg.site == "x"
    cfg = load_config(ToolSettings, parser.parse_args([]), env={"DOANET_PATH": "env.wav", "DOANET_FILES": "c"})
    assert cfg.path == "env.wav" and cfg.files == ("c",)


@dataclass(frozen=True)
class BandSettings(ServiceConfig):
    band_hz: tuple[float, ...] = setting((300.0, 3500.0), "band", nargs=2)


def test_fixed_count_tuple_flag() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser, BandSettings)
    assert load_config(BandSettings, parser.parse_args(["--band-hz", "1000", "6000"]), env={}).band_hz == (1000, 6000)
    assert load_config(BandSettings, parser.parse_args([]), env={"DOANET_BAND_HZ": "50,60"}).band_hz == (50, 60)


def test_a_fixed_count_setting_with_another_count_names_its_key() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser, BandSettings)
    with pytest.raises(ConfigError, match="'band_hz' from --band-hz: needs 2 values, got 3"):
        load_config(BandSettings, parser.parse_args(["--band-hz", "1000", "6000", "7000"]), env={})
    with pytest.raises(ConfigError, match="'band_hz' from DOANET_BAND_HZ: needs 2 values, got 1"):
        load_config(BandSettings, parser.parse_args([]), env={"DOANET_BAND_HZ": "50"})
