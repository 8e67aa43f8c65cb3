"""``diflux train``: practise a DI-flux measurement on simulated instruments."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "practise a measurement on simulated instruments (or watch the autopilot do one)"
DESCRIPTION = """\
Training without hardware: the simulated fluxgate, variometer and scalar magnetometer run behind
real serial ports (ptys) and Modbus TCP and are read through the same drivers an observatory
uses.  A virtual theodolite is turned with keys (arrows: 1 deg, , . 0.01 deg, < > 0.001 deg,
up/down: vertical circle, t: transit, m: sight the mark, g: go to Hz V, Enter: take the
reading).  Blunders can be injected (a 10' misread, a gon/degree slip, the wrong face) to
practise the redo (F3).  At the end: a score against the simulator's truth (D, I and base-value
errors, time per reading, blunders caught), plus the session file, report and journal.

--autopilot runs a complete session hands-free through the same UI (headless).

examples:
  diflux train
  diflux train --autopilot --seed 3 --out demo
  diflux train --latitude -5 --longitude -40 --scheme equatorial   (equatorial practice)
  diflux train --blunders misread,gon,face --delta 4 --eps -5
  diflux train --autopilot --resume demo/journal.jsonl             (continue after a crash)
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--autopilot", action="store_true", help="run the session hands-free (headless)")
    p.add_argument("--seed", type=int, default=1, help="seed of the simulated field and noise (1)")
    p.add_argument("--out", metavar="DIR", help="output directory (default: diflux-training-TIME)")
    p.add_argument("--resume", metavar="JOURNAL", help="continue the session of this journal")
    p.add_argument("--station", metavar="STATION.yaml", help="station profile (bundled default)")
    p.add_argument("--latitude", type=float, help="practise at this latitude (deg) instead")
    p.add_argument("--longitude", type=float, default=12.68, help="with --latitude (deg, 12.68)")
    p.add_argument("--field", metavar="D,I,F", help="main field instead of IGRF (deg, deg, nT)")
    p.add_argument(
        "--scheme",
        default=None,
        help="adjust-s, adjust-s-ab (default), equatorial, conventional or a YAML file",
    )
    p.add_argument("--alpha", type=float, help="tilt alpha (deg); default from the inclination")
    p.add_argument("--unit", choices=("deg", "gon", "dms"), default="deg", help="angle unit")
    p.add_argument("--delta", type=float, default=2.5, help="sensor misalignment delta (arcmin)")
    p.add_argument("--eps", type=float, default=-3.5, help="sensor misalignment eps (arcmin)")
    p.add_argument("--offset", type=float, default=6.0, help="fluxgate offset (nT)")
    p.add_argument("--sign", type=int, choices=(1, -1), default=1, help="sensor sign")
    p.add_argument("--noise", type=float, default=0.05, help="fluxgate noise (nT rms)")
    p.add_argument(
        "--blunders",
        default="misread",
        help="comma list of misread, gon, face to inject; 'none' for none (misread)",
    )
    p.add_argument("--disturbed", action="store_true", help="a disturbed field (tens of nT/min)")
    p.add_argument("--stop-after", type=int, help=argparse.SUPPRESS)  # tests: hang after N


def run(args: argparse.Namespace) -> int:
    from diflux.errors import InputError
    from diflux.journal import read_journal
    from diflux.scheme import default_scheme, scheme_by_name
    from diflux.sim.theodolite import InstrumentErrors
    from diflux.training import BLUNDERS, Autopilot, Trainer
    from diflux.ui.app import DifluxApp
    from diflux.ui.launch import (
        config_for_station,
        default_out_dir,
        field_tuple,
        open_journal,
        run_app,
        simulated_backend,
    )

    blunders = [] if args.blunders in ("none", "") else args.blunders.split(",")
    for b in blunders:
        if b not in BLUNDERS:
            raise InputError(f"unknown blunder {b!r} (use {', '.join(BLUNDERS)} or none)",
                             source="--blunders")  # fmt: skip
    seed = args.seed
    if args.resume:
        events = read_journal(args.resume).events
        info = next((e.get("training") for e in events if e.get("type") == "session"), None)
        if info:
            seed, blunders = int(info.get("seed", seed)), list(info.get("blunders", blunders))
        out_dir = Path(args.out) if args.out else Path(args.resume).parent
    else:
        out_dir = Path(args.out) if args.out else default_out_dir("training")
        out_dir.mkdir(parents=True, exist_ok=True)
    station = args.station
    if args.latitude is not None:
        if not -90 <= args.latitude <= 90:
            raise InputError(f"{args.latitude:g} is not a latitude", source="--latitude")
        station = {
            "code": "TRN", "name": f"training at {args.latitude:g} deg",
            "latitude": args.latitude, "longitude": args.longitude, "elevation": 0,
            "pillars": {"A": {"f_difference": 0.0}},
            "marks": {"M1": {"pillar": "A", "azimuth": 178.3455}},
        }  # fmt: skip
    errors = InstrumentErrors.from_arcmin(args.delta, args.eps, args.offset, args.sign)
    field = field_tuple(args.field)
    journal, measurement, warnings = open_journal(out_dir, args.resume)
    try:
        backend, sim = simulated_backend(
            seed=seed, station=station, field=field, errors=errors, disturbed=args.disturbed
        )
    except BaseException:
        journal.close()
        raise
    sim.fluxgate.noise = float(args.noise)
    cfg = config_for_station(sim.station, sim.pillar, entry_unit=args.unit, sensor_sign=args.sign,
                             observer="trainee", theodolite="virtual", fluxgate="simulated",
                             capture_window=0.3)  # fmt: skip
    if field is not None:
        cfg.expected_field = {"D": round(field[0], 1), "I": round(field[1], 1), "F": field[2]}
    inc = float(cfg.expected_field.get("I", 60.0))
    scheme_name = args.scheme or (default_scheme(inc).name if abs(inc) < 30 else "adjust-s-ab")
    scheme_by_name(scheme_name, inc, args.alpha)  # a clear error before the UI starts
    trainer = Trainer(sim, blunders, seed)
    app = DifluxApp(backend, journal, out_dir, measurement=measurement, config=cfg,
                    scheme_name=scheme_name, alpha=args.alpha, training=trainer,
                    resume_warnings=warnings)  # fmt: skip
    autopilot = Autopilot(stop_after=args.stop_after) if args.autopilot else None
    code = run_app(app, autopilot)
    for w in warnings:
        print(f"diflux train: {w}")
    if app.outputs:
        print(f"diflux train: session, report and journal written to {out_dir}")
        for k, v in (app.score or {}).items():
            print(f"  {k}: {v}")
    return code
