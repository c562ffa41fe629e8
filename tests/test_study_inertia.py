"""Study 3 (``explore inertia``): the t_R match of the inertial spin family, the flag of a bad
match, the observables at the match and the verdict, on synthetic inputs with known answers."""
import math

import numpy as np
import pytest

from delay_vicsek_ros.experiments.studies import inertia
from delay_vicsek_ros.params import load_config

FAMILY = {0.5: (10.0, 1.0), 1.0: (20.0, 1.0), 2.0: (40.0, 2.0)}


def test_match_interpolates_linearly_between_the_bracketing_points():
    m = inertia.match((15.0, 0.5), FAMILY)
    assert m["bracketed"] and not m["flag"] and m["z"] == 0.0
    assert m["chi"] == pytest.approx(0.75, abs=1e-12)
    assert m["weights"] == pytest.approx({0.5: 0.5, 1.0: 0.5})
    # the grid's errors add linearly (same seeds at every χ): 0.5·1 + 0.5·1
    assert m["t_R"] == 15.0 and m["t_R_err"] == pytest.approx(1.0, rel=1e-12)
    # χ's error: the combined t_R error through the local slope dt_R/dχ = 20
    assert m["chi_err"] == pytest.approx(math.hypot(0.5, 1.0) / 20.0, rel=1e-12)
    m = inertia.match((35.0, 1.0), FAMILY)
    assert m["chi"] == pytest.approx(1.75, abs=1e-12)
    assert m["weights"] == pytest.approx({1.0: 0.25, 2.0: 0.75})
    assert m["t_R_err"] == pytest.approx(0.25 * 1.0 + 0.75 * 2.0, rel=1e-12)
    # a grid point hit exactly, a NaN point skipped, the first bracket (smallest χ) taken
    assert inertia.match((20.0, 1.0), FAMILY)["chi"] == pytest.approx(1.0)
    assert inertia.match((30.0, 1.0), FAMILY | {1.5: (math.nan, 1.0)})["chi"] == pytest.approx(
        1.5)
    bumpy = {0.1: (12.0, 1.0), 0.2: (8.0, 1.0), 0.3: (12.0, 1.0), 0.4: (20.0, 1.0)}
    assert inertia.match((10.0, 1.0), bumpy)["chi"] == pytest.approx(0.15)


def test_a_target_outside_the_family_takes_the_end_and_is_flagged_beyond_2_se():
    low = inertia.match((5.0, 1.0), FAMILY)           # 5 below the floor 10, SE √2: z = 3.5
    assert not low["bracketed"] and low["chi"] == 0.5 and low["weights"] == {0.5: 1.0}
    assert low["z"] == pytest.approx(5 / math.sqrt(2)) and low["flag"]
    near = inertia.match((8.0, 1.0), FAMILY)          # 2 below: z = 1.4, a fair match
    assert near["chi"] == 0.5 and near["z"] == pytest.approx(2 / math.sqrt(2)) and not near["flag"]
    high = inertia.match((50.0, 2.0), FAMILY)
    assert high["chi"] == 2.0 and high["flag"] and high["z"] == pytest.approx(10 / math.sqrt(8))
    none = inertia.match((math.nan, 1.0), FAMILY)
    assert math.isnan(none["chi"]) and none["flag"] and none["weights"] == {}
    assert math.isnan(inertia.match((10.0, 1.0), {1.0: (math.nan, 1.0)})["chi"])


def test_observable_at_the_match_and_the_verdict_rule():
    m = inertia.match((15.0, 0.5), FAMILY)
    v, e = inertia.at_match(m, {0.5: (0.2, 0.1), 1.0: (0.6, 0.3), 2.0: (9.0, 9.0)})
    assert v == pytest.approx(0.4) and e == pytest.approx(0.2)
    assert inertia.compare((0.9, 0.05), (0.5, 0.05)) == "up"
    assert inertia.compare((0.5, 0.05), (0.9, 0.05)) == "down"
    assert inertia.compare((0.6, 0.05), (0.5, 0.05)) == "same"
    assert inertia.inertia_verdict([("up", False), ("up", False)]) == "supported"
    assert inertia.inertia_verdict([("up", False), ("up", True)]) == "inconclusive"
    assert inertia.inertia_verdict([("up", False), ("down", False)]) == "not supported"
    assert inertia.inertia_verdict([("down", True), ("up", False)]) == "inconclusive"
    assert inertia.inertia_verdict([]) == "inconclusive"


def test_the_ism_moves_and_turns_like_the_vicsek_model_per_step():
    spin = inertia.SIZES["full"]["spin"]
    p = load_config("collective_turn", inertia.spin_params(spin, 1.0))
    assert p.speed * p.spin_time_step == pytest.approx(load_config("collective_turn").speed)
    assert p.turn_angle == load_config("collective_turn").turn_angle
    assert (p.coupling, p.friction, p.inertia) == (spin["coupling"], spin["friction"], 1.0)


# ----------------------------------------------------------------------------- end to end
def _kick(t, scale):
    return {"phi_steps": t.astype(np.int64), "polarization": 1.0 - 0.02 * np.exp(-t / scale),
            "start": np.asarray(0)}


def _turn(kept, spread, n=50):
    t = np.arange(n)
    return {"steps": t, "leader_contacts": np.full(n, 3 if kept else 0, np.int64),
            "follower_angle": np.zeros(n), "final_clusters": np.asarray(1),
            "final_largest": np.asarray(1.0), "final_gyration": np.asarray(1.0),
            "final_spread": np.asarray(spread), "phi_steps": t, "polarization": np.ones(n)}


@pytest.mark.parametrize("tau5_scale,verdict", [(10.0, "supported"), (40.0, "inconclusive")])
def test_study_on_synthetic_runs(tau5_scale, verdict):
    """Kick curves Φ = 1 − D e^{−t/T} (t_R = T ln 100): the family χ = 0.5, 1, 2 has T = 4, 8, 16,
    τ = 0 has T = 5 (matched at χ = 0.625), τ = 5 has T = 10 (χ = 1.25) or 40 (beyond the
    family: flagged). Half of the τ = 5 turns lose the leader, none of the ISM's; in the fast
    turns only the inertial ISM keeps every leader."""
    cfg = dict(inertia.SIZES["smoke"]) | {"delays": (0, 5), "inertias": (0.5, 1.0, 2.0),
                                          "runs": 20, "kick_runs": 4}
    t = np.arange(0.0, 400.0)
    scales = {("delay", 0): 5.0, ("delay", 5): tau5_scale, ("spin", 0.5): 4.0,
              ("spin", 1.0): 8.0, ("spin", 2.0): 16.0, ("control", cfg["control"]["inertia"]): 6.0}
    spreads = {1.0: 0.1, 2.0: 0.5}
    runs = {}
    for (model, x), scale in scales.items():
        for s in range(cfg["kick_runs"]):
            runs[("kick", model, x, s)] = _kick(t, scale)
        for s in range(cfg["runs"]):
            kept = not (model == "delay" and x == 5 and s % 2)
            runs[("turn", model, x, s)] = _turn(kept, spreads.get(x, 0.01))
    for key in inertia.fast_models(cfg):              # fast turns: only χ = 1 keeps them all
        for rate in cfg["fast"]["rates"]:
            for s in range(cfg["runs"]):
                runs[("fast", key, rate, s)] = _turn(key == "ISM χ=1" or s % 2 == 0, 0.01)
    res = inertia.compute(cfg, runs)
    assert res["t_R_spin"][1.0][0] == pytest.approx(8 * math.log(100), abs=0.05)
    m0 = res["match"][0]
    assert m0["bracketed"] and m0["chi"] == pytest.approx(0.625, abs=2e-3)
    rows = inertia.claims(cfg, res)
    assert rows[0].verdict == "supported"                   # 1 → 0.5 ± 0.11
    assert rows[1].verdict == verdict
    m5 = res["match"][5]
    if verdict == "supported":
        assert m5["chi"] == pytest.approx(1.25, abs=2e-3) and not m5["flag"]
        assert inertia.matched(res, 5, inertia._spread)[0] == pytest.approx(0.2, abs=1e-3)
        assert "⚠" not in rows[1].measured
    else:
        assert m5["chi"] == 2.0 and m5["flag"] and "⚠" in rows[1].measured
    assert inertia.kept(res["control"]["turn"]) == (1.0, 0.0)
    assert rows[3].verdict == "supported"                   # fast turns: 1 vs 0.5 ± 0.11
    assert res["fast"][("delay τ=5", 2e-3)][0] == 0.5
