"""`diflux monitor` and `diflux sim` end to end (real ptys and sockets, short runs)."""

from __future__ import annotations

import json
import threading
import time

import yaml
from diflux.drivers.config import bundled
from diflux.sim.servers import free_tcp_port
from diflux.sim.setup import SimulatedSetup

from diflux.cli import main


def test_monitor_json_lines_against_the_simulators(tmp_path, capsys):
    with SimulatedSetup(seed=4) as sim:
        cfg = tmp_path / "instruments.yaml"
        cfg.write_text(yaml.safe_dump(sim.instruments_dict()))
        rc = main(["monitor", "--config", str(cfg), "--seconds", "2.5", "--json"])
    out = capsys.readouterr().out
    records = [json.loads(line) for line in out.splitlines()]
    assert rc == 0
    samples = [r for r in records if r["type"] == "sample"]
    assert {r["source"] for r in samples} == {"fluxgate", "variometer", "scalar",
                                              "modbus_variometer"}  # fmt: skip
    fg = [r for r in samples if r["source"] == "fluxgate"]
    assert len(fg) >= 10 and all(r["units"] == {"s": "nT"} for r in fg)
    last = {r["name"]: r for r in records if r["type"] == "status"}
    assert {n: r["state"] for n, r in last.items()} == dict.fromkeys(last, "ok")


def test_monitor_without_instruments_says_why(tmp_path, capsys):
    cfg = tmp_path / "i.yaml"
    cfg.write_text(f"instruments:\n  fg: {{driver: fluxgate, port: {tmp_path}/ttyX}}\n")
    rc = main(["monitor", "--config", str(cfg), "--seconds", "0.6"])
    out = capsys.readouterr().out
    assert rc == 1
    assert "reconnecting" in out and "cannot open port" in out and "no data from: fg" in out
    assert "Traceback" not in out


def test_monitor_bad_config_is_one_line_exit_2(tmp_path, capsys):
    cfg = tmp_path / "i.yaml"
    cfg.write_text("instruments:\n  fg: {driver: fluxgate, port: /x, latency: -1}\n")
    rc = main(["monitor", "--config", str(cfg), "--seconds", "0.1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "instruments.fg.latency" in err and str(cfg) in err


def test_sim_command_serves_the_bundled_instruments(tmp_path, monkeypatch, capsys):
    """`diflux sim` publishes its ports where the bundled instruments.yaml looks for them."""
    monkeypatch.setenv("DIFLUX_SIM_DIR", str(tmp_path / "sim"))
    port = free_tcp_port()
    sim_cfg = tmp_path / "sim.yaml"
    sim_cfg.write_text(f"modbus: {{port: {port}}}\ncontrol: {{port: 0}}\n")
    inst = yaml.safe_load(bundled("instruments.yaml").read_text())
    inst["instruments"]["modbus_variometer"]["port"] = port
    inst_cfg = tmp_path / "instruments.yaml"
    inst_cfg.write_text(yaml.safe_dump(inst))
    result = {}
    th = threading.Thread(
        target=lambda: result.update(rc=main(["sim", "--config", str(sim_cfg), "--seconds", "5"]))
    )
    th.start()
    try:
        t_end = time.monotonic() + 3
        while not (tmp_path / "sim" / "scalar").exists() and time.monotonic() < t_end:
            time.sleep(0.05)
        rc = main(["monitor", "--config", str(inst_cfg), "--seconds", "2.5", "--json"])
    finally:
        th.join(10)
    out = capsys.readouterr().out
    assert rc == 0 and result["rc"] == 0
    assert f"{tmp_path}/sim/fluxgate" in out and f"127.0.0.1:{port}" in out
    sources = {json.loads(x)["source"] for x in out.splitlines() if x.startswith('{"type": "sample"')}
    assert sources == {"fluxgate", "variometer", "scalar", "modbus_variometer"}
    assert not (tmp_path / "sim" / "fluxgate").exists()  # links removed on stop


def test_help_texts():
    import pytest

    for cmd in ("sim", "monitor"):
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0


def test_sim_port_in_use_is_one_clear_line(tmp_path, monkeypatch, capsys):
    import socket

    monkeypatch.setenv("DIFLUX_SIM_DIR", str(tmp_path / "sim"))
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        cfg = tmp_path / "sim.yaml"
        cfg.write_text(f"modbus: {{port: {port}}}\ncontrol: {{port: 0}}\n")
        rc = main(["sim", "--config", str(cfg), "--seconds", "0.5"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"cannot listen on 127.0.0.1:{port}" in err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "sim" / "fluxgate").exists()  # ptys closed again
