"""Secure by default (design.md §6.3): the command lines bind 127.0.0.1 unless told otherwise."""

from __future__ import annotations

import pytest

from autopilot.__main__ import build_parser, config_from_args
from autopilot.mavlink.sockets import check_reachable, exposure_warning, is_loopback
from gcs_scripts.flight.launch import SitlPair
from sitl.__main__ import build_parser as sitl_parser


def cfg(*argv):
    return config_from_args(build_parser().parse_args(list(argv)))


def test_every_autopilot_socket_binds_loopback_by_default():
    c = cfg()
    assert c.sim_bind == ("127.0.0.1", 4560)
    assert c.gcs_bind == ("127.0.0.1", 18570) and c.api_bind == ("127.0.0.1", 14580)
    assert sitl_parser().parse_args([]).bind == "127.0.0.1"


def test_bind_sets_every_host_and_a_links_own_host_wins():
    c = cfg("--bind", "0.0.0.0", "--instance", "2")
    assert {c.sim_bind[0], c.gcs_bind[0], c.api_bind[0]} == {"0.0.0.0"}
    assert (c.sim_bind[1], c.gcs_bind[1], c.api_bind[1]) == (4562, 18572, 14582)
    c = cfg("--gcs-bind", "0.0.0.0:18570", "--api-bind", "0")
    assert c.gcs_bind == ("0.0.0.0", 18570) and c.api_bind == ("127.0.0.1", 0)
    assert c.sim_bind[0] == "127.0.0.1"


def test_a_destination_off_this_machine_needs_an_explicit_bind_host():
    with pytest.raises(ValueError, match="--bind"):
        cfg("--gcs", "192.0.2.1:14550")
    assert cfg("--gcs", "192.0.2.1:14550", "--gcs-bind", "0.0.0.0:18570").gcs_remote == ("192.0.2.1", 14550)
    with pytest.raises(ValueError, match="--bind"):
        check_reachable("--autopilot", "127.0.0.1", "192.0.2.1", "--bind")


def test_only_a_non_loopback_bind_is_warned_about_in_one_line():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.1")
    assert exposure_warning("p", "GCS link", "127.0.0.1", 1) is None
    w = exposure_warning("p", "GCS link", "0.0.0.0", 18570)
    assert "\n" not in w and "0.0.0.0:18570" in w and "exposed to the network" in w


def test_the_launcher_passes_a_bind_host_to_both_processes_only_when_given():
    pair = SitlPair(ports="px4", instance=3)
    pair.stop()  # (nothing started: removes its private directory)
    assert "--bind" not in pair.autopilot_argv and "--bind" not in pair.sitl_argv
    pair = SitlPair(ports="px4", instance=3, bind="0.0.0.0")
    pair.stop()
    for argv in (pair.autopilot_argv, pair.sitl_argv):
        assert argv[argv.index("--bind") + 1] == "0.0.0.0"


def test_the_launcher_passes_a_signing_key_file_to_the_autopilot_only(tmp_path):
    pair = SitlPair(ports="px4", instance=3, signing_key_file=tmp_path / "key")
    pair.stop()
    argv = pair.autopilot_argv
    assert argv[argv.index("--signing-key-file") + 1] == str(tmp_path / "key")
    assert "--signing-key-file" not in pair.sitl_argv


def test_a_signing_key_file_gives_the_same_secret_as_the_option(tmp_path):
    key = tmp_path / "key"
    key.write_text("pass phrase\n")
    key.chmod(0o600)
    assert cfg("--signing-key-file", str(key)).signing_key == cfg("--signing-key", "pass phrase").signing_key
    with pytest.raises(ValueError, match="cannot read"):
        cfg("--signing-key-file", str(tmp_path / "missing"))
