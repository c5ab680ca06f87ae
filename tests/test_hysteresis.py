"""Hysteresis and reachability across the fold near the onset of the fast flow."""

import granflow
from granflow.studies.branches.hysteresis import ramp, reachable_states


def test_slow_ramp_jumps_at_the_onset_going_up_and_at_the_fold_going_down():
    sc = granflow.Planar()
    fold = granflow.branch(sc, 0.40, 0.46).fold_points[0].V        # independent: the BVP
    onset = granflow.onset_velocity(sc)
    assert fold < onset
    r = ramp(sc, 0.40, 0.46, n=13)
    assert r["all_converged"]
    ups = [j for j in r["jumps"] if j[0] == "up"]
    downs = [j for j in r["jumps"] if j[0] == "down"]
    assert len(ups) == 1 and len(downs) == 1
    _, Va, Vb, da, db = ups[0]
    assert da == 0.0 and db > 0 and Va <= onset <= Vb          # leaves the bed-only state
    _, Va, Vb, da, db = downs[0]
    assert da > 0 and db == 0.0 and Vb <= fold <= Va           # falls off the fast branch


def test_reachable_states_in_the_bistable_range():
    # between the fold (0.4197) and the onset (0.4435) both the bed-only state and the
    # upper fast branch are stable; each start ends on one of them
    out = reachable_states(granflow.Planar(V=0.43), mode="pseudo")
    assert set(out) == {"rest", "hot"}
    for v in out.values():
        assert v["success"], v["message"]
        assert v["delta"] == 0.0 or v["delta"] > 0.5
