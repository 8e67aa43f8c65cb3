"""The solver against simulated sets with known truth."""

import numpy as np
import pytest

from diflux import solver
from diflux.model import field_unit_vector
from diflux.synth import Truth, random_truth, simulate_readings

NOISE = 0.5


def _problem(tr: Truth, r: dict) -> solver.Problem:
    return solver.Problem(np.radians(r["phi"]), np.radians(r["xi"]), r["s"], tr.F, tr.sensor_sign,
                          meridian=r["meridian"])  # fmt: skip


def _expected(tr: Truth) -> np.ndarray:
    return field_unit_vector(np.radians(tr.D), np.radians(tr.I))


def _errors(res, tr):
    err = np.degrees(res.p[:4]) - [tr.D, tr.I, tr.delta, tr.epsilon]
    err[0] = (err[0] + 180) % 360 - 180
    return np.append(err, res.p[4] - tr.s_offset)


@pytest.mark.parametrize("scheme", ["new", "conventional", "random"])
def test_random_geometries_recover_truth_within_errors(scheme):
    """|I| 0..85 deg, collimation to 5', offsets to 50 nT, both sensor signs.  Errors are
    normalised by the reported standard errors rescaled to the true noise (sigma_S estimated from
    3 degrees of freedom is itself noisy)."""
    rng = np.random.default_rng({"new": 1, "conventional": 2, "random": 3}[scheme])
    zs = []
    for _ in range(150):
        tr = random_truth(rng)
        r = simulate_readings(tr, scheme, rng, noise=NOISE)
        res = solver.solve(_problem(tr, r), expected_b=_expected(tr), reject_outliers=False)
        assert res.converged, (res.message, tr)
        std_true = res.std / res.sigma_s * NOISE
        zs.append(_errors(res, tr) / np.r_[np.degrees(std_true[:4]), std_true[4]])
    z = np.array(zs)
    assert np.all(np.abs(z) < 5.5)
    assert np.all(np.abs(z.std(axis=0) - 1) < 0.2)


def test_high_latitude_with_large_collimation_converges():
    """I = 81 deg, eps = 4': plain Gauss-Newton from zero collimation is known to go astray."""
    rng = np.random.default_rng(81)
    for k in range(40):
        eps = (4 if k % 2 else -4) / 60
        tr = Truth(D=19.4, I=81.0, F=57570.0, delta=rng.uniform(-4, 4) / 60, epsilon=eps,
                   s_offset=rng.uniform(-50, 50))  # fmt: skip
        for scheme in ("new", "conventional"):
            r = simulate_readings(tr, scheme, rng, noise=1.0)
            res = solver.solve(_problem(tr, r), expected_b=_expected(tr))
            assert res.converged
            assert res.sigma_s < 3.0
            assert abs(_errors(res, tr)[3]) * 60 < 0.2


def test_near_magnetic_equator():
    rng = np.random.default_rng(0)
    for I in (-3.0, -0.5, 0.0, 0.7, 4.0):
        tr = Truth(D=-20.0, I=I, F=30000.0, delta=2 / 60, epsilon=-3 / 60, s_offset=10.0)
        r = simulate_readings(tr, "new", rng, noise=0.5)
        res = solver.solve(_problem(tr, r), expected_b=_expected(tr))
        assert res.converged
        err = _errors(res, tr)
        assert abs(err[1]) * 3600 < 10 and abs(err[0]) * 3600 < 10


def test_apriori_rows_allow_fewer_than_five_readings():
    rng = np.random.default_rng(7)
    tr = Truth(D=4.3, I=64.4, F=48600.0, delta=1 / 60, epsilon=-2 / 60, s_offset=3.0)
    r = simulate_readings(tr, "new", rng, noise=0.3)
    keep = [0, 2, 4, 9]  # W and E horizontal, one tilted up, one down
    pr = solver.Problem(np.radians(r["phi"][keep]), np.radians(r["xi"][keep]), r["s"][keep], tr.F, 1.0)
    assert solver.solve(pr).status is solver.Status.TOO_FEW_READINGS
    pr.apriori = solver.Apriori(
        np.radians(tr.delta), np.radians(0.5 / 60), np.radians(tr.epsilon), np.radians(0.5 / 60)
    )
    res = solver.solve(pr, expected_b=_expected(tr))
    assert res.ok
    assert abs(_errors(res, tr)[0]) * 60 < 0.5 and abs(_errors(res, tr)[1]) * 60 < 0.5


def test_apriori_pulls_collimation_toward_prior():
    rng = np.random.default_rng(8)
    tr = Truth(delta=2 / 60, epsilon=-3 / 60)
    r = simulate_readings(tr, "new", rng, noise=2.0)
    free = solver.solve(_problem(tr, r), expected_b=_expected(tr))
    pr = _problem(tr, r)
    pr.apriori = solver.Apriori(
        np.radians(tr.delta), np.radians(0.01 / 60), np.radians(tr.epsilon), np.radians(0.01 / 60)
    )
    tight = solver.solve(pr, expected_b=_expected(tr))
    assert abs(np.degrees(tight.p[3]) - tr.epsilon) < abs(np.degrees(free.p[3]) - tr.epsilon) + 1e-9
    assert tight.std[3] < free.std[3]


def test_all_horizontal_is_named():
    rng = np.random.default_rng(9)
    tr = Truth()
    r = simulate_readings(tr, "new", rng, noise=0.5, repeat=2)
    horiz = np.isin(np.round(r["xi"]), [90, 270])
    pr = solver.Problem(np.radians(r["phi"][horiz]), np.radians(r["xi"][horiz]), r["s"][horiz], tr.F, 1.0)
    res = solver.solve(pr, expected_b=_expected(tr))
    assert res.status is solver.Status.RANK_DEFICIENT
    assert "all readings horizontal: I is undetermined" in res.message


def test_one_face_only_is_rank_deficient_without_apriori():
    rng = np.random.default_rng(10)
    tr = Truth(I=64.4)
    r = simulate_readings(tr, "new", rng, noise=0.5, repeat=2)
    left = np.sin(np.radians(r["xi"])) > 0
    horiz_left = left & np.isin(np.round(r["xi"]), [90])
    idx = np.flatnonzero(horiz_left | (left & (r["xi"] < 90)))
    pr = solver.Problem(np.radians(r["phi"][idx]), np.radians(r["xi"][idx]), r["s"][idx], tr.F, 1.0)
    res = solver.solve(pr, expected_b=_expected(tr))
    # a single face cannot separate eps from the offset to good accuracy: either named as
    # rank deficient or with huge error bars
    assert res.status is solver.Status.RANK_DEFICIENT or res.std[3] > 10 * NOISE / tr.F


def test_blunder_is_rejected_with_reason_and_keep_all_keeps_it():
    rng = np.random.default_rng(11)
    tr = Truth(D=4.3, I=64.4, F=48600.0, delta=1 / 60, epsilon=-2 / 60, s_offset=5.0)
    r = simulate_readings(tr, "new", rng, noise=0.5, repeat=2)
    r["phi"][6] += 10 / 60  # a misread of 10' in one horizontal circle reading
    res = solver.solve(_problem(tr, r), expected_b=_expected(tr))
    assert not res.used[6]
    assert res.reasons[6].startswith("outlier: studentised residual")
    assert res.used.sum() == len(r["s"]) - 1
    assert abs(_errors(res, tr)[0]) * 60 < 0.1
    kept = solver.solve(_problem(tr, r), expected_b=_expected(tr), reject_outliers=False)
    assert kept.used.all() and kept.sigma_s > 5 * res.sigma_s


def test_rejection_never_goes_below_five_readings():
    rng = np.random.default_rng(12)
    tr = Truth()
    r = simulate_readings(tr, "conventional", rng, noise=0.5)
    r["s"][:3] += [80.0, -60.0, 90.0]
    res = solver.solve(_problem(tr, r), expected_b=_expected(tr))
    assert res.used.sum() >= 5


def test_sense_from_expected_field_for_null_readings():
    rng = np.random.default_rng(13)
    tr = Truth(s_offset=0.0)
    r = simulate_readings(tr, "new", rng, noise=0.0, setting=0.0)
    r["s"][:] = 0.0  # null method: every S zero, b and -b fit equally
    pr = _problem(tr, r)
    for b in (_expected(tr), -_expected(tr)):
        res = solver.solve(pr, expected_b=b)
        assert res.ok and res.sense_from == "expected field"
        assert field_unit_vector(res.p[0], res.p[1]) @ b > 0.99
    res = solver.solve(pr)
    assert any("no expected field" in w for w in res.warnings)
    # conventional null set: the meridian readings fix magnetic north, the expectation the rest
    r = simulate_readings(tr, "conventional", rng, noise=0.0, setting=0.0)
    r["s"][:] = 0.0
    res = solver.solve(_problem(tr, r), expected_b=_expected(tr))
    assert field_unit_vector(res.p[0], res.p[1]) @ _expected(tr) > 0.99


def test_data_decide_the_sense_against_a_wrong_expectation():
    rng = np.random.default_rng(14)
    tr = Truth(s_offset=0.0)
    r = simulate_readings(tr, "new", rng, noise=0.3, setting=40.0)  # S well away from zero
    res = solver.solve(_problem(tr, r), expected_b=-_expected(tr))
    assert res.sense_from == "data"
    assert field_unit_vector(res.p[0], res.p[1]) @ _expected(tr) > 0.999
    assert any("opposite to the expected field" in w for w in res.warnings)


def test_convergence_on_random_suite():
    rng = np.random.default_rng(99)
    failures = 0
    for k in range(600):
        tr = random_truth(rng)
        r = simulate_readings(tr, ("new", "conventional", "random")[k % 3], rng, noise=1.0)
        res = solver.solve(_problem(tr, r), expected_b=_expected(tr))
        failures += not res.converged or abs(_errors(res, tr)[1]) > 0.05
    assert failures == 0
