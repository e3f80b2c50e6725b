"""The numba backend of the vector env against the pymunk world (benchmarks.vector_fidelity):
the fidelity bounds, at full size where marked ``fidelity`` (CI runs those once)."""

from __future__ import annotations

import json

import pytest

from benchmarks import vector_fidelity as vf


def test_without_contacts_the_backends_agree_to_1e9_m_over_100_steps():
    result = vf.no_contact_gap(starts=10, steps=100, seed=0)
    assert result["touched"] < result["starts"]  # the comparison covers some runs
    assert result["max_gap_m"] <= 1e-9


@pytest.mark.fidelity
def test_flock_spacing_at_rest_agrees_within_a_centimetre():
    result = vf.spacing_at_rest(flocks=30, num_sheep=30, steps=300, seed=2)
    # the clusters started overlapping: contacts pushed them apart to the field's spacing
    assert result["pymunk"] > 0.2 and result["numba"] > 0.2
    assert result["difference_m"] <= 0.01


@pytest.mark.slow
@pytest.mark.fidelity
def test_drive_from_behind_over_1000_starts_agrees():
    result = vf.policy_outcomes("drive-from-behind", starts=1000, seed=1, start="unconstrained")
    a, b = result["numba"], result["pymunk"]
    assert abs(a["success"] - b["success"]) <= 0.03
    assert abs(a["time_to_goal"] - b["time_to_goal"]) <= 0.05 * b["time_to_goal"]


@pytest.mark.slow
@pytest.mark.fidelity
def test_a_1000_trial_aa_training_curve_agrees_within_its_ci():
    """The AA training curves of both backends over 1,000 trials (two blocks of 500, three
    learner seeds) agree block by block and both learn; the published comparison
    (docs/vector_fidelity.md) runs 2,000 trials with four seeds."""
    result = vf.aa_curves(trials=1000, seeds=(0, 1, 2), block=500, progress=False)
    assert all(result["blocks_agree"]), result
    # and learning happened on both backends: the last block beats the first
    for backend in vf.BACKENDS:
        curve = result[backend]["block_success"]
        assert curve[-1] > curve[0]


@pytest.mark.fidelity
def test_tracking_under_the_scripted_trackers_agrees_where_bodies_touch():
    """tracking_v0's numba backend against its pymunk backend from the same seeds: the
    trackers, target and sheep touch in a tenth of the steps or more, and the tracked
    fractions' 95% intervals overlap; the table states both and whether they overlap."""
    from benchmarks.task_fidelity import tracking_outcomes

    result = tracking_outcomes(episodes=40, seed=3, max_cycles=200)
    assert result["contact_share"] > 0.05
    a, b = result["numba"]["tracked_fraction_ci"], result["pymunk"]["tracked_fraction_ci"]
    assert a[0] <= b[1] and b[0] <= a[1]
    assert 0.2 < result["pymunk"]["tracked_fraction"] < 1.0  # the trackers do track
    row = next(
        line for line in vf.to_markdown({"tracking": result}).splitlines() if "tracking_v0" in line
    )
    assert "3 scripted trackers, 5 sheep (40 episodes of 200 steps" in row
    assert "(CIs overlap)" in row


@pytest.mark.fidelity
def test_hunting_under_the_scripted_hunters_agrees():
    """hunting_v0's numba backend against its pymunk backend from the same seeds under the
    scripted hunters: captures happen (contacts, on both), and the all-caught shares' and the
    captures' 95% intervals overlap; the table states both."""
    from benchmarks.task_fidelity import hunting_outcomes

    result = hunting_outcomes(episodes=30, seed=4, max_cycles=300)
    for key in ("all_caught", "captures"):
        a, b = result["numba"][key + "_ci"], result["pymunk"][key + "_ci"]
        assert a[0] <= b[1] and b[0] <= a[1], key
    assert result["pymunk"]["captures"] > 1.0 and result["numba"]["captures"] > 1.0
    rows = [line for line in vf.to_markdown({"hunting": result}).splitlines() if "hunting" in line]
    assert len(rows) == 2 and all("(CIs overlap)" in row for row in rows)


def test_block_agreement_rejects_curves_far_apart():
    """The agreement rule is not vacuous: wilson/mean_ci give finite, ordered intervals and a
    0.5 vs 0.9 split over many trials lies outside them."""
    lo, hi = vf.wilson(450, 500)
    assert 0.86 < lo < 0.9 < hi < 0.93
    assert not lo <= 0.5 <= hi


def test_the_comparisons_resume_and_run_the_same_in_a_pool(tmp_path, monkeypatch):
    """Each comparison is saved as it finishes, in the tabled order; a rerun runs only the
    missing ones; two local processes give what one does. (Cheap stand-ins for the parts.)"""
    calls = []

    def part(k):
        def run(a):
            calls.append(k)
            return {"value": a.seed * 10 + k, "starts": a.starts}

        return run

    monkeypatch.setattr(vf, "PARTS", {f"part{k}": part(k) for k in range(3)})
    monkeypatch.setattr(vf, "to_markdown", lambda result: json.dumps(result))
    monkeypatch.setattr(vf, "plot", lambda result, path: path.write_text("figure"))
    one, pool = tmp_path / "one", tmp_path / "pool"
    vf.main(["--out", str(one), "--seed", "4", "--starts", "7"])
    saved = json.loads((one / "fidelity.json").read_text())
    assert list(saved) == ["settings", "part0", "part1", "part2"]
    assert saved["part2"] == {"value": 42, "starts": 7} and calls == [0, 1, 2]
    del saved["part1"]
    (one / "fidelity.json").write_text(json.dumps(saved))
    vf.main(["--out", str(one), "--seed", "4", "--starts", "7"])
    assert calls == [0, 1, 2, 1]  # only the missing comparison ran again
    vf.main(["--out", str(pool), "--seed", "4", "--starts", "7", "--workers", "2"])
    assert (pool / "fidelity.json").read_text() == (one / "fidelity.json").read_text()
    with pytest.raises(SystemExit):
        vf.main(["--out", str(one), "--seed", "5"])  # another run's settings are refused


def test_a_dense_cell_runs_both_physics_with_the_numba_sweeps_set_and_renders_its_rows():
    """The contact-heavy comparison at a tiny size: five herders and 30 sheep touch in many
    steps, the numba solver's sweeps are recorded, and both rows state whether the intervals
    overlap."""
    result = vf.policy_outcomes(
        "drive-from-behind", 3, 7, "constrained", num_sheep=30, num_herders=5, numba_iterations=40
    )
    assert result["num_herders"] == 5 and result["numba_iterations"] == 40
    assert result["contact_share"] > 0.1
    rows = vf.to_markdown({"policy_drive_dense_n30": result}).splitlines()
    dense = [row for row in rows if "M = 5, N = 30" in row]
    assert len(dense) == 2
    assert all("numba solver_iterations = 40" in row for row in dense)
    assert all("(CIs overlap)" in row or "(CIs DO NOT overlap)" in row for row in dense)


def test_the_published_dense_rows_show_the_gap_and_its_fix():
    """docs/vector_fidelity.md, as the site's fidelity section reads it: with the default
    solvers five herders bring 100 sheep home more often on numba than on pymunk, intervals
    apart; with 100 numba sweeps the intervals overlap; 30 sheep agree with the defaults."""
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "vector_fidelity.md").read_text()
    success = [line for line in text.splitlines() if "M = 5" in line and "): success |" in line]
    assert len(success) == 3
    (default_30,) = [row for row in success if "N = 30" in row]
    (default_100,) = [row for row in success if "N = 100" in row and "default solvers" in row]
    (swept_100,) = [row for row in success if "solver_iterations = 100" in row]
    numba, pymunk = (float(cell.split()[0]) for cell in default_100.split("|")[2:4])
    assert numba > pymunk and "(CIs DO NOT overlap)" in default_100
    assert "(CIs overlap)" in swept_100 and "(CIs overlap)" in default_30
    assert "| 0.745 [" in default_100 and "| 0.410 [" in default_100 and "| 0.410 [" in swept_100
