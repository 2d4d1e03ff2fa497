"""Flight logs end to end (design.md §6.4): a short flight is logged as ULog, and stock and own
ground-station tools fetch it over the MAVLink log protocol.

Flight card: arm, take off to 2 m, hold, land, auto-disarm; then

* the log directory (``logs/`` beside the pair's parameter file) holds one .ulg that pyulog reads
  with the expected topics and the flight's STATUSTEXTs;
* ``navig8 logs list`` shows it, ``navig8 logs download last`` fetches it byte for byte and
  ``navig8 logs plot`` draws it;
* MAVProxy, headless (``log list``, then ``log download latest FILE``), fetches the same bytes.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

import pytest
from pyulog import ULog

from gcs_scripts import navig8
from gcs_scripts.flight.processes import Proc

pytestmark = pytest.mark.e2e

EXPECTED_TOPICS = {"sensor_combined", "vehicle_local_position", "vehicle_attitude", "estimator_status",
                   "trajectory_setpoint", "actuator_outputs", "vehicle_status", "navig8_control"}
MAVPROXY_MISSING = importlib.util.find_spec("MAVProxy") is None


def _navig8(capsys, *args: str) -> str:
    """``navig8 ARGS`` in this process (the CLI's own code; a subprocess would only add its imports)."""
    capsys.readouterr()
    code = navig8.main(list(args))
    out = capsys.readouterr()
    assert code == 0, out.out + out.err
    return out.out


def test_a_short_flight_is_logged_listed_downloaded_and_plotted(start_pair, tmp_path, capsys):
    pair = start_pair()
    v = pair.connect()
    v.arm()
    v.takeoff(2.0)
    v.wait_altitude(1.9, 2.1, hold_s=2.0, timeout_s=20)
    v.change_mode("LAND")
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=10)
    v.close()  # the API port is free for the tools
    files = sorted((pair.params_path.parent / "logs").glob("*.ulg"))
    assert len(files) == 1, files
    log = ULog(str(files[0]))
    assert EXPECTED_TOPICS <= {d.name for d in log.data_list}
    texts = [m.message for m in log.logged_messages]
    assert any(t.startswith("Armed") for t in texts) and any(t.startswith("Disarmed") for t in texts), texts
    z = log.get_dataset("vehicle_local_position").data["z"]
    assert z.min() < -1.8  # it flew: 2 m up (NED)

    listing = _navig8(capsys, "logs", "list", "--connect", pair.api_connect)
    assert listing.split()[0] == "0" and f"{files[0].stat().st_size / 1e3:.1f} kB" in listing, listing
    out = _navig8(capsys, "logs", "download", "last", "--out", str(tmp_path / "dl"),
                  "--connect", pair.api_connect)
    got = sorted((tmp_path / "dl").glob("*.ulg"))
    assert len(got) == 1 and got[0].read_bytes() == files[0].read_bytes(), out
    pngs = _navig8(capsys, "logs", "plot", str(got[0]), "--out", str(tmp_path / "png")).split()
    assert [Path(p).name.rsplit("_", 1)[1] for p in pngs] == ["position.png", "attitude.png", "actuators.png"]
    assert all(Path(p).stat().st_size > 10_000 for p in pngs)

    if MAVPROXY_MISSING:
        pytest.skip("MAVProxy not installed (pip install --no-deps MAVProxy; docs/ground-stations.md: Real "
                    "ground-station clients): the navig8 part passed")
    home = tmp_path / "home"
    home.mkdir()
    mavproxy = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
    argv = [mavproxy] if mavproxy else [sys.executable, "-m", "MAVProxy.mavproxy"]
    target = tmp_path / "mavproxy.ulg"
    # udpin: MAVProxy can send only once the vehicle was heard, so the list repeats (2 s, 4 s);
    # "log download latest" needs it and runs once (5 s): "repeat clean" (5.5 s) ends the repeats
    # before either runs again (a new list would reset the download)
    cmds = (f"module unload ftp; repeat add 2 log list; repeat add 5 log download latest {target}; "
            "repeat add 5.5 repeat clean")
    proc = Proc([*argv, f"--master=udpin:127.0.0.1:{pair.api_port}", "--daemon", "--non-interactive",
                 "--source-system=250", "--state-basedir", str(tmp_path), "--nowait", f"--cmd={cmds}"],
                env={"HOME": str(home), "MPLCONFIGDIR": str(tmp_path / "mpl")}, cwd=tmp_path)
    with proc:
        proc.wait_for_line(r"Log 0\s+numLogs 1\s+lastLog 0", timeout_s=60)
        proc.wait_for_line(rf"Finished downloading {target}", timeout_s=60)
    assert target.read_bytes() == files[0].read_bytes()
    assert EXPECTED_TOPICS <= {d.name for d in ULog(str(target)).data_list}
