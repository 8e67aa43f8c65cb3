"""Do two versions of diflux give the same answers?  A regression corpus for changes that should
not change results (speed work, refactoring).  Not a unit test.

Run with the old code, then with the new::

    git worktree add /tmp/old <commit>
    (cd /tmp/old && PYTHONPATH=/tmp/old python /path/to/benchmarks/compare_versions.py save /tmp/old.pkl)
    python benchmarks/compare_versions.py check /tmp/old.pkl

The corpus (``--synthetic``/``--ded`` set its size; 1,906 sets by default): MagPy's example6a/6b
with the 1-s variometer file, the stored sessions of ``tests/data``, real DED sets with fresh noise
of 2-6 nT (every fifth with two blunders), and simulated sets of every scheme, both variometer
orientations, with and without variometer and scalar data, some with a blunder.  ``check``
prints every set whose used readings, rejection reasons, warnings or status differ, and the
largest change of the parameters (in standard errors) and of the standard errors (relative).
"""

from __future__ import annotations

import argparse
import copy
import glob
import pickle
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from diflux import evaluate, parse_session
from diflux.errors import InputError
from diflux.evaluation.legacy import magpy_to_session
from diflux.evaluation.synth import random_truth, simulate_session
from diflux.io.iaga2002 import read_iaga2002
from diflux.io.magpy_di import read_magpy_di
from diflux.io.session import load_session

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"


def corpus(n_ded: int, n_synthetic: int) -> Iterator[tuple[str, dict]]:
    """(name, session mapping) of every set of the corpus, the same for every version."""
    sec = read_iaga2002(DATA / "magpy" / "example5-0640-0820.sec")
    for name in ("example6a.txt", "example6b.txt"):
        yield name, magpy_to_session(read_magpy_di(DATA / "magpy" / name), variometer=sec)[0]
    for path in sorted(glob.glob(str(DATA / "*" / "*.session.json"))):
        yield Path(path).name, load_session(path).raw
    rng = np.random.default_rng(5)
    ded = [load_session(p).raw for p in sorted(glob.glob(str(DATA / "usgs" / "*.session.json")))]
    for k in range(n_ded):
        m = copy.deepcopy(ded[k % len(ded)])
        for rd in m["readings"]:
            rd["s"] = float(rd["s"]) + float(rng.normal(0.0, 2.0 + 2 * (k % 3)))
        if k % 5 == 0:
            m["readings"][k % 17]["s"] = float(m["readings"][k % 17]["s"]) + 40.0
            m["readings"][(k + 3) % 17]["s"] = float(m["readings"][(k + 3) % 17]["s"]) - 35.0
        yield f"ded{k}", m
    for k in range(n_synthetic):
        truth = random_truth(np.random.default_rng(100 + k))
        m, _ = simulate_session(
            truth,
            scheme=("new", "conventional", "random")[k % 3],
            seed=k,
            noise=(0.3, 1.0, 4.0)[k % 3],
            variation=(0.0, 5.0, 20.0)[k % 3],
            with_variometer=k % 4 != 0,
            scalar=k % 5 != 0,
            orientation="XYZ" if k % 7 == 0 else "HEZ",
        )
        if k % 6 == 0:
            j = k % len(m["readings"])
            m["readings"][j]["s"] = float(m["readings"][j]["s"]) + 60.0
        yield f"synthetic{k}", m


def summary(mapping: dict, name: str) -> dict:
    """What must not change: status, used readings, reasons, warnings; and the numbers."""
    try:
        r = evaluate(parse_session(mapping, name))
    except InputError as err:
        return {"status": f"input error: {err}"}
    return {
        "status": str(r.solve.status),
        "used": np.asarray(r.solve.used).tolist(),
        "reasons": list(r.solve.reasons),
        "warnings": list(r.warnings),
        "p": np.asarray(r.solve.p, float),
        "std": np.asarray(r.solve.std, float),
    }


def check(old: dict, new: dict) -> None:
    """Print the sets whose outcome differs and the largest numerical changes."""
    differ, worst_p, worst_std = 0, 0.0, 0.0
    for name, a in old.items():
        b = new.get(name, {})
        if any(a.get(k) != b.get(k) for k in ("status", "used", "reasons", "warnings")):
            differ += 1
            print(f"differs: {name}")
        if "p" in a and "p" in b:
            ok = np.isfinite(a["std"]) & (a["std"] > 0)
            if ok.any():
                worst_p = max(worst_p, float(np.max(np.abs(a["p"] - b["p"])[ok] / a["std"][ok])))
                worst_std = max(worst_std, float(np.max(np.abs(a["std"] - b["std"])[ok] / a["std"][ok])))
    print(
        f"{len(old)} sets: {differ} with another outcome; parameters moved by at most {worst_p:.2g} "
        f"standard errors, standard errors by at most {worst_std:.2g} relative"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["save", "check"], help="save this version's answers, or compare")
    ap.add_argument("file", help="the answers of the other version (pickle)")
    ap.add_argument("--ded", type=int, default=400, help="noisy copies of the real DED sets")
    ap.add_argument("--synthetic", type=int, default=1500, help="simulated sets")
    args = ap.parse_args()
    answers = {name: summary(m, name) for name, m in corpus(args.ded, args.synthetic)}
    if args.mode == "save":
        with open(args.file, "wb") as f:
            pickle.dump(answers, f)
        print(f"{len(answers)} sets saved to {args.file}")
        return
    with open(args.file, "rb") as f:
        check(pickle.load(f), answers)


if __name__ == "__main__":
    main()
