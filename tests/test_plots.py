"""Plots: cos(2 phi) fit against a known pattern, normality check, PNGs and data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from diflux import evaluate
from diflux.cli import main
from diflux.evaluation.synth import simulate_session
from diflux.reporting import plots

PNG = b"\x89PNG\r\n\x1a\n"


def test_cos2phi_fit_recovers_a_known_pattern():
    rng = np.random.default_rng(0)
    az = rng.uniform(0, 360, 40)
    r = 1.0 + 3.0 * np.cos(np.radians(2 * (az - 20.0))) + rng.normal(0, 0.5, 40)
    f = plots.fit_cos2phi(az, r)
    assert f["amplitude"] == pytest.approx(3.0, abs=0.4)
    assert f["phase"] == pytest.approx(20.0, abs=5.0)
    assert f["a"] == pytest.approx(1.0, abs=0.3) and f["significant"]
    f0 = plots.fit_cos2phi(az, rng.normal(0, 0.5, 40))
    assert not f0["significant"]
    assert plots.fit_cos2phi(az[:3], r[:3])["amplitude"] is None


def test_magnetic_theodolite_pattern_in_an_evaluation(tmp_path: Path):
    s, _ = simulate_session(scheme="random", seed=5, noise=0.3, repeat=3)
    clean = evaluate(s, keep_all=True)
    az = clean.azimuth
    for r, a in zip(s["readings"], az, strict=True):  # a theodolite magnetised along one axis
        r["s"] = round(r["s"] + 6.0 * np.cos(np.radians(2 * a)), 2)
    bad = evaluate(s, keep_all=True)
    d_bad = plots.residual_azimuth(bad, tmp_path / "bad.png")
    d_ok = plots.residual_azimuth(clean, tmp_path / "ok.png")
    assert d_bad["fit"]["significant"] and d_bad["fit"]["amplitude"] > 1.5  # partly absorbed
    assert not d_ok["fit"]["significant"]
    assert (tmp_path / "bad.png").read_bytes()[:8] == PNG
    json.dumps(d_bad)  # data are JSON-able


def test_normality(tmp_path: Path):
    s, _ = simulate_session(scheme="random", seed=8, noise=1.0)
    d = plots.residual_normality(evaluate(s, keep_all=True), tmp_path / "qq.png")
    assert d["n"] == len(s["readings"]) and d["gaussian"] is True
    assert (tmp_path / "qq.png").read_bytes()[:8] == PNG
    assert plots.normality(np.array([0, 0, 0, 0, 0, 0, 0, 50.0]))["gaussian"] is False


def test_histories_and_export_command(tmp_path: Path):
    paths = []
    for k in range(3):
        s, _ = simulate_session(seed=k, start=1535528520.0 + 86400.0 * k)
        s["theodolite"] = "T010B"
        p = tmp_path / f"s{k}.session.json"
        p.write_text(json.dumps(s))
        paths.append(str(p))
    out = tmp_path / "plots"
    assert main(["export", "plots", *paths, "-o", str(out)]) == 0
    for name in ("s0_residuals.png", "s0_qq.png", "instrument_history.png", "baseline_history.png"):
        assert (out / name).read_bytes()[:8] == PNG
    hist = json.loads((out / "history.json").read_text())
    b = hist["baseline_history"]
    assert b["orientation"] == "HEZ" and len(b["H"]) == 3 and b["units"]["D"] == "arcmin"
    assert list(hist["instrument_history"]["series"]) == ["T010B"]
    assert len(hist["instrument_history"]["series"]["T010B"]["epsilon"]) == 3
