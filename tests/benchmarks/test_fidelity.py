"""The fidelity battery's probes and report, and the contact scaling they check (door_gym.model.timestep_scaling)."""

import json

import numpy as np
import pytest

from benchmarks.fidelity import battery as F
from benchmarks.fidelity.cli import main
from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF
from door_gym.model.mechanisms import FAMILIES
from door_gym.model.timestep_scaling import contact_settings
from door_gym.registration import V3_PHYSICS


def _stiffness(solref, d=0.95):
    tc, dr = solref
    return d / (tc * dr) ** 2  # MuJoCo: k = d / (d_max tc dampratio)^2 (d_max ~ d)


@pytest.mark.parametrize("timestep", [0.001, 0.002])
def test_contact_settings_are_v2s_up_to_two_milliseconds(timestep):
    c = contact_settings(timestep)
    assert c["timestep"] == timestep and c["impratio"] == 10.0 and c["pad_solref"] == (0.004, 3.0)
    assert c["end_stop_solref"] == END_STOP_SOLREF and c["end_stop_solimp"] == END_STOP_SOLIMP


@pytest.mark.parametrize("timestep", [0.0025, 0.05 / 12, 0.005])
def test_contact_settings_keep_the_stiffness_creep_and_penetration(timestep):
    c, ref = contact_settings(timestep), contact_settings(0.002)
    tc = c["pad_solref"][0]
    assert tc == pytest.approx(2 * timestep) and c["end_stop_solref"] == (pytest.approx(2 * timestep), 1.0)
    # the pads' stiffness k ~ 1 / (tc dampratio)^2 is v2's; still overdamped
    assert _stiffness(c["pad_solref"]) == pytest.approx(_stiffness(ref["pad_solref"]))
    assert c["pad_solref"][1] >= 1.0
    # friction creep ~ 1 / (b impratio) with b = 2 / tc: v2's
    assert tc / c["impratio"] == pytest.approx(ref["pad_solref"][0] / ref["impratio"])
    # a stop's steady penetration ~ (1 - d) tc^2: v2's, for d0 and d_width
    for i in (0, 1):
        assert (1 - c["end_stop_solimp"][i]) * tc ** 2 == pytest.approx((1 - END_STOP_SOLIMP[i]) * 0.004 ** 2)
    assert c["end_stop_solimp"][2:] == END_STOP_SOLIMP[2:]


@pytest.mark.parametrize("bad", [0.0, -0.001, 0.0051, float("nan")])
def test_contact_settings_reject_timesteps_outside_the_range(bad):
    with pytest.raises(ValueError, match="timestep"):
        contact_settings(bad)


def test_v3_physics_is_the_scaling_at_five_milliseconds():
    assert V3_PHYSICS == contact_settings(0.005) and V3_PHYSICS["timestep"] == 0.005


@pytest.mark.parametrize("family", FAMILIES)
def test_v3_end_stops_yield_as_v2s_at_the_force_limit(family):
    for end in ("closed", "open"):
        v2 = F.stop_penetration({}, family, end)
        v3 = F.stop_penetration(dict(V3_PHYSICS), family, end)
        clamped = F.stop_penetration({"timestep": 0.005}, family, end)
        assert 0.0 <= v3 < 1.0 and abs(v3 - v2) <= max(0.02, 0.25 * v2), (family, end, v2, v3)
        assert clamped > 1.5 * v2  # without the scaling MuJoCo's clamp makes every stop softer


@pytest.mark.parametrize("along", ["bar", "across"])
def test_the_grasp_slips_at_the_same_pull_in_v2_and_v3(along):
    v2 = F.grasp_ramp({}, along)["slip_force_n"]
    v3 = F.grasp_ramp(dict(V3_PHYSICS), along)["slip_force_n"]
    # Coulomb: two pads at 70 N each, friction 1 -> 140 N, plus the last ramp increment
    assert 135 <= v2 <= 155 and abs(v3 / v2 - 1) <= F.PASS_SLIP_FORCE_REL, (v2, v3)


def test_candidates_name_their_overrides_and_bad_names_raise():
    assert F.candidate_kwargs("ref") == {}
    assert F.candidate_kwargs("clamped-5") == {"timestep": 0.005}
    assert F.candidate_kwargs("scaled-5")["pad_solref"] == [0.01, 1.2]
    for bad in ("scaled-4", "stiff-5", "5"):
        with pytest.raises(ValueError, match="candidate"):
            F.candidate_kwargs(bad)


def test_a_battery_run_resumes_and_reports(tmp_path, capsys):
    out, report = tmp_path / "fid", tmp_path / "fidelity.md"
    argv = ["--candidates", "ref,scaled-5", "--parts", "grasp,determinism", "--out", str(out), "--report", str(report)]
    assert main(argv) == 0
    g = json.loads((out / "scaled-5" / "grasp.json").read_text())
    assert g["overrides"]["timestep"] == 0.005 and set(g["stops_mm"]) == set(FAMILIES)
    assert json.loads((out / "ref" / "determinism.json").read_text())["identical"] is True
    text = report.read_text()
    assert "| `scaled-5` | 5.00 ms (10) |" in text and "✓" in text
    stamp = (out / "ref" / "grasp.json").stat().st_mtime_ns
    assert main(argv) == 0  # the parts exist: read, not run again
    assert (out / "ref" / "grasp.json").stat().st_mtime_ns == stamp
    with pytest.raises(SystemExit):
        main(["--parts", "nope", "--out", str(out)])
    with pytest.raises(SystemExit, match="--fuzz-candidates"):
        main(["--candidates", "ref", "--fuzz-candidates", "scaled-5", "--parts", "grasp", "--out", str(out)])
    with pytest.raises(ValueError, match="candidate"):
        main(["--candidates", "ref,scaled-9", "--out", str(out)])


def test_policy_statistics_pair_the_episodes():
    from benchmarks.fidelity.report import _rel

    rows = [{"success": True, "outcome": "success", "peak_force": 10.0, "time_s": 5.0, "peak_handle_speed": 0.1},
            {"success": False, "outcome": "excessive_force", "peak_force": 101.0, "time_s": 2.0, "peak_handle_speed": 0.2}]
    s = F.id_stats(rows)
    assert s["successes"] == 1 and s["success_rate"] == 0.5 and s["median_time_to_open"] == 5.0
    assert s["median_peak_force"] == pytest.approx(55.5) and s["failures"] == {"excessive_force": 1}
    assert _rel(11.0, 10.0) == pytest.approx(0.1) and _rel(None, 1.0) is None
    assert np.isfinite(s["wilson95"]).all()
