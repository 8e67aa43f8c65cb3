"""Residual plot: superseded readings labelled and kept off the scale; fit significance."""

from __future__ import annotations

import copy

import numpy as np

from diflux import evaluate
from diflux.evaluation.synth import simulate_session
from diflux.reporting import plots

PNG = b"\x89PNG\r\n\x1a\n"


def test_superseded_reading_neither_rejected_nor_scaling_the_axis(tmp_path):
    s, _ = simulate_session(scheme="random", seed=5, noise=0.3, repeat=2)
    bad = copy.deepcopy(s["readings"][3])
    bad["s"] = bad["s"] + 800.0  # the observer redid this one
    bad["superseded"] = True
    s["readings"].insert(3, bad)
    res = evaluate(s)
    d = plots.residual_azimuth(res, tmp_path / "r.png")
    assert (tmp_path / "r.png").read_bytes()[:8] == PNG
    assert d["superseded"][3] and not d["used"][3] and sum(d["superseded"]) == 1
    used = np.array([x for x, u in zip(d["residual"], d["used"], strict=True) if u])
    assert d["ylim"][1] < 50.0 and d["ylim"][1] > used.max() and d["ylim"][0] < used.min()
    assert any(t.startswith("superseded by a redo (1, 1 off scale)") for t in d["legend"])
    assert not any(t.startswith("rejected") for t in d["legend"])


def test_fit_legend_says_when_not_significant(tmp_path):
    s, _ = simulate_session(scheme="random", seed=5, noise=0.3, repeat=3)
    d = plots.residual_azimuth(evaluate(s, keep_all=True), tmp_path / "ok.png")
    assert not d["fit"]["significant"]
    assert any(t.startswith("cos 2phi fit") and t.endswith("(not significant)") for t in d["legend"])
