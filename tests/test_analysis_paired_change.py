"""``analysis/paired_change.py``: the paired change of a replicated study's drifts, on summaries with known answers.

Two top-level summaries of the same points and replicas: the new one's
excess drifts are the old one's times a known factor, one run changes
state.  The median paired log change is that factor's log, its interval
holds it, the state change is counted and named, and runs drifting in only
one study are left out of the drift's statistics.  The median's interval
is the sign test's order statistics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vane_dem import storage

import paired_change

SCENE = '[grains]\ntangential = "mindlin_rescale/force"\n[numerics]\nskin = "0.2 d"\n[study]\nreplicas = 8\n'


def _summary(factor: float = 1.0, flip: tuple[str, int] | None = None, text: str = SCENE) -> dict:
    rng = np.random.default_rng(7)
    points = []
    for name in ("level0.3_delta0.03_f40", "level0.45_delta0.06_f40"):
        runs = []
        for k in range(8):
            x = float(np.exp(rng.normal(math.log(1e-5), 0.6)))
            state = "arrested" if flip == (name, k) else "drifting"
            runs.append({"replica": k, "state": state, "excess": [factor * x, 0.8 * factor * x, 1.2 * factor * x]})
        points.append({"name": name, "runs": runs})
    return {"points": points, "provenance": {"scene": {"text": text}}}


def test_a_known_factor_and_a_state_change_are_found(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir(), new.mkdir()
    storage.write_json(old / "summary.json", _summary())
    thin = SCENE.replace('skin = "0.2 d"', 'skin = "0.2 d"\nrun_skin = "0.05 d"')
    storage.write_json(new / "summary.json",
                                     _summary(1.5, flip=("level0.45_delta0.06_f40", 3), text=thin))
    res = paired_change.compare(old, new)
    assert res["paired_runs"] == 16 and res["drifting_in_both"] == 15 and res["state_changes"] == 1
    assert res["state_change_list"] == [{"point": "level0.45_delta0.06_f40", "replica": 3,
                                         "old_state": "drifting", "new_state": "arrested"}]
    assert res["log_change_median"] == pytest.approx(math.log(1.5), rel=1e-12)
    lo, hi = res["log_change_median_ci"]
    assert lo == pytest.approx(math.log(1.5)) and hi == pytest.approx(math.log(1.5))
    assert all(p["gmean_ratio"] == pytest.approx(1.5) for p in res["points"].values())
    assert res["old_numerics"]["run_skin"] == "0.2 d" and res["new_numerics"]["run_skin"] == "0.05 d"
    assert 0.3 < res["replica_scatter_log"] < 1.2  # drawn with 0.6
    assert res["within_0.1_percent"] == 0
    assert res["abs_log_change_p90"] == pytest.approx(math.log(1.5)) == pytest.approx(res["abs_log_change_max"])
    assert "x1.500" in paired_change.table(res) and "0 of 15 runs within 0.1 %" in paired_change.table(res)


def test_the_medians_interval_is_the_sign_tests():
    x = np.arange(1.0, 21.0)  # n = 20: ranks 6 and 15 (P(B <= 5) = 0.021 < 0.025 < P(B <= 6))
    assert paired_change.median_ci(x) == (6.0, 15.0)
    assert paired_change.median_ci(x[::-1].copy()) == (6.0, 15.0)
    lo, hi = paired_change.median_ci(np.array([3.0, 1.0, 2.0]))  # too few for 95 %: the extremes
    assert (lo, hi) == (1.0, 3.0)


def test_a_changed_probe_fate_and_the_thresholds_it_moves_are_named(tmp_path):
    """Replica 1's second probe flows in the new study: its sigma_D moves; replica 0's probes and sigma_D do not."""
    loads = {0: [(10.0, "arrests"), (20.0, "flows"), (15.0, "arrests")], 1: [(10.0, "arrests"), (20.0, "arrests")]}
    later = {0: loads[0], 1: [(10.0, "arrests"), (20.0, "flows"), (15.0, "flows")]}
    for folder, probes, sd in (("old", loads, {0: 17.3, 1: 22.4}), ("new", later, {0: 17.3, 1: 12.2})):
        base = tmp_path / folder
        s = _summary()
        s["replica_list"] = [{"index": k, "folder": f"replicas/r0{k}", "sigma_D_measured": sd[k]} for k in (0, 1)]
        storage.write_json(base / "summary.json", s)
        for k, ps in probes.items():
            storage.write_json(base / f"replicas/r0{k}/summary.json",
                               {"sigma_D_measured": {"probes": [{"sigma": x, "state": st} for x, st in ps]}})
    res = paired_change.compare(tmp_path / "old", tmp_path / "new")
    assert res["sigma_D_changed"] == 1
    assert res["sigma_D_abs_log_change_max"] == pytest.approx(math.log(22.4 / 12.2))
    # 15 Pa is probed in one study only: not a pair
    assert res["probe_fate_changes"] == [{"replica": 1, "sigma": 20.0, "old": "arrests", "new": "flows"}]
    text = paired_change.table(res)
    assert "changed on 1 of 2" in text and "probe at 20 Pa, replica 1: arrests -> flows" in text
