"""sitl-bridge command line: parsing, one-line errors, a short real run."""

import pytest

from sitl_support import free_port, recv
from mavlink_mission.wind import WindError, parse_wind
from sitl_bridge.cli import UsageError, build_parser, config_from_args, main, parse_home
from sitl_bridge.vehicle import open_link


def test_parse_home_and_wind():
    home = parse_home("47.397742,8.545594,488")
    assert (home.lat_deg, home.lon_deg, home.alt_m) == (47.397742, 8.545594, 488.0)
    east, north = parse_wind("5,270").east_north_m_s  # from the west: blows east
    assert east == pytest.approx(5.0) and north == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(UsageError):
        parse_home("47,8")
    with pytest.raises(UsageError):
        parse_home("147,8,0")
    with pytest.raises(WindError):
        parse_wind("fast,90")


def test_config_from_args(tmp_path):
    key = tmp_path / "key"
    key.write_text("secret passphrase\n")
    args = build_parser().parse_args(["--connect", "udpout:127.0.0.1:14550", "--connect", "tcpin:127.0.0.1:5760",
                                      "--home", "1,2,3", "--speedup", "100", "--wind", "5,90", "--seed", "9",
                                      "--signing-key-file", str(key)])
    cfg = config_from_args(args)
    assert cfg.endpoints == ("udpout:127.0.0.1:14550", "tcpin:127.0.0.1:5760")
    assert cfg.speedup == 100.0 and cfg.seed == 9 and len(cfg.signing_key) == 32
    assert cfg.flight.wind_east == pytest.approx(-5.0)
    assert cfg.launch_heading == pytest.approx(0.0)


@pytest.mark.parametrize("argv, text", [
    (["--connect", "udpout:127.0.0.1:14550", "--home", "x"], "--home"),
    (["--connect", "bogus", "--home", "1,2,3"], "--connect"),
    (["--connect", "udpout:127.0.0.1:99999", "--home", "1,2,3"], "the port must be 1-65535, got 99999"),
    (["--connect", "udpout:127.0.0.1:1", "--home", "1,2,3", "--speedup", "-1"], "--speedup"),
    (["--connect", "udpout:127.0.0.1:1", "--home", "1,2,3", "--signing-key-file", "/nonexistent/k"], "signing"),
])
def test_user_mistakes_are_one_line(capsys, argv, text):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0] and "Traceback" not in err[0]


def test_missing_arguments_exit_nonzero(capsys):
    assert main([]) != 0
    assert "Traceback" not in capsys.readouterr().err


def test_runs_for_duration_and_talks():
    port = free_port()
    gcs = open_link(f"udpin:127.0.0.1:{port}", 255, 190, None)
    try:
        import threading
        result = {}
        t = threading.Thread(target=lambda: result.setdefault("rc", main(
            ["--connect", f"udpout:127.0.0.1:{port}", "--home", "47.397742,8.545594,488", "--speedup", "10",
             "--duration", "1.5"])))
        t.start()
        assert recv(gcs, ["HEARTBEAT"], timeout=3.0) is not None
        t.join(10.0)
        assert result.get("rc") == 0
    finally:
        gcs.close()


def test_southern_latitudes_need_no_equals_sign():
    from sitl_bridge.cli import build_parser, join_negative_values

    argv = join_negative_values(["--connect", "udpout:127.0.0.1:14550", "--home", "-35.363261,149.165230,584"])
    assert build_parser().parse_args(argv).home == "-35.363261,149.165230,584"
    assert join_negative_values(["--home", "--speedup", "2"]) == ["--home", "--speedup", "2"]
