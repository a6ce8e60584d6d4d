"""Analysis: alignment (Appendix A), peaks, metrics and CLI, on synthetic and real data."""
import json

import numpy as np
import pytest

from analysis.__main__ import main as analysis_main
from scipy.signal import butter, sosfiltfilt

from analysis.align import VARIABLES, align_samples, align_uniform, lowpass, onset_index, truncate
from analysis.human import bundled_trials, load_trial, model_coordinates
from analysis.metrics import errors, rmse_table
from analysis.peaks import velocity_peaks


def minimum_jerk(t, T, D):
    s = np.clip(t / T, 0, 1)
    return D * (10 * s**3 - 15 * s**4 + 6 * s**5), D / T * (30 * s**2 - 60 * s**3 + 30 * s**4)


def two_bumps(t, t1=0.35, t2=0.85, h1=0.3, h2=0.25, w=0.12):
    return h1 * np.exp(-0.5 * ((t - t1) / w) ** 2) + h2 * np.exp(-0.5 * ((t - t2) / w) ** 2)


def test_lowpass_keeps_slow_and_removes_fast_without_lag():
    dt = 0.001
    t = np.arange(0, 3, dt)
    slow, fast = np.sin(2 * np.pi * 1 * t), 0.5 * np.sin(2 * np.pi * 40 * t)
    y = lowpass(slow + fast, dt)
    mid = slice(500, -500)
    # Forward-backward 2nd-order Butterworth at 8 Hz: gain |H|^2 = 1 / (1 + (f/8)^4), no phase.
    # 1 Hz keeps 0.9998 of its amplitude; 40 Hz keeps 0.0016 (0.5 -> 0.0008). Bound 0.02.
    assert np.max(np.abs(y[mid] - slow[mid])) < 0.02


def test_onset_of_a_known_movement_on_jittered_samples():
    """Rest until t = 1.0 s, then a 1.2 s minimum-jerk movement, sampled at ~92 Hz with jitter."""
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.0103, 0.0141, 300))
    x, v = minimum_jerk(t - 1.0, 1.2, 0.25)
    sig = {"x": x - 0.25, "xdot": v, "phi": np.zeros_like(t), "phidot": np.zeros_like(t)}
    a = align_samples(t, sig)
    # Speed first exceeds 0.02 m/s at s where 30 D/T (s^2 - 2 s^3 + s^4) = 0.02.
    s = np.linspace(0, 0.5, 100001)
    vel = 30 * 0.25 / 1.2 * (s**2 - 2 * s**3 + s**4)
    t_cross = 1.0 + 1.2 * s[np.argmax(vel > 0.02)] - t[0]
    # The 8 Hz zero-phase filter rounds the corner of the profile: within 15 ms of the truth.
    assert abs(a.onset_s - t_cross) < 0.015
    # Resampled on the 0.01 s grid from onset by PCHIP: matches the analytic trajectory.
    grid = t[0] + a.onset_s + np.arange(a.length) * 0.01
    np.testing.assert_allclose(a.data["x"], minimum_jerk(grid - 1.0, 1.2, 0.25)[0] - 0.25, atol=2e-5)


def test_onset_needs_80_ms_above_threshold():
    dt = 0.01
    v = np.zeros(200)
    v[50:57] = 0.1        # 70 ms: a blip, not an onset
    v[100:] = 0.1
    assert onset_index(v, dt) == 100
    with pytest.raises(ValueError, match="no movement onset"):
        onset_index(np.zeros(100), dt)


def test_peaks_of_synthetic_profiles():
    dt = 0.01
    t = np.arange(0, 1.5, dt)
    p = velocity_peaks(two_bumps(t), dt)
    np.testing.assert_allclose(p.times_s, [0.35, 0.85], atol=0.011)
    assert p.ratio == pytest.approx(0.3 / 0.25, rel=0.01)
    one = velocity_peaks(minimum_jerk(t, 1.2, 0.25)[1], dt)
    assert len(one.times_s) == 1 and np.isnan(one.ratio) and not one.two_peaks
    # A wiggle of 5 mm/s on a single burst is not a second peak (prominence floor 0.01 m/s).
    wiggly = minimum_jerk(t, 1.2, 0.25)[1] + 0.005 * np.sin(2 * np.pi * 3 * t)
    assert len(velocity_peaks(wiggly, dt).times_s) == 1
    # Peaks closer than 0.15 s count once.
    close = two_bumps(t, 0.5, 0.6, 0.3, 0.3, 0.03)
    assert len(velocity_peaks(close, dt).times_s) == 1


def test_rmse_and_nrmse_known_answer():
    n = 100
    base = {"x": np.linspace(-0.25, 0, n), "xdot": np.sin(np.linspace(0, np.pi, n)),
            "phi": np.linspace(0, 0.1, n), "phidot": np.linspace(0, 1, n)}
    trial = align_uniform({**base, "xdot": base["xdot"] * 0.3 + 0.05}, 0.01)
    _, (cut,) = truncate([[trial]])
    sim = {k: v[:cut[0].length] + 0.01 for k, v in cut[0].data.items()}
    table = rmse_table(cut, sim)
    for var in ("x", "xdot", "phi", "phidot"):
        assert table["rmse"][var][0] == pytest.approx(0.01)
        assert table["nrmse"][var][0] == pytest.approx(100 * 0.01 / np.ptp(cut[0].data[var]))


def test_rmse_table_of_many_trials_equals_each_trials_errors():
    """The stacked computation (one array op per variable over all trials) gives exactly the
    numbers of eq. (14) trial by trial. Broken once (on purpose): the mean over the trial axis
    (axis 0) instead of time -> fails."""
    rng = np.random.default_rng(4)
    trials = [align_uniform({v: rng.standard_normal(130 + 7 * i).cumsum() * 0.01 for v in VARIABLES}, 0.01)
              for i in range(5)]
    n, (cut,) = truncate([trials])
    sim = {v: rng.standard_normal(n) * 0.01 for v in VARIABLES}
    table = rmse_table(cut, sim)
    for i, t in enumerate(cut):
        e = errors(t.data, sim)
        for k in ("rmse", "nrmse"):
            assert [table[k][v][i] for v in VARIABLES] == [e[k][v] for v in VARIABLES]


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_lowpass_uses_the_filter_of_its_sampling_rate(dt):
    """The filter design is cached per sampling interval; the output is that of a fresh design."""
    v = np.random.default_rng(1).standard_normal(400)
    lowpass(v, 0.01 if dt == 0.001 else 0.001)  # the other rate's design cached too
    np.testing.assert_array_equal(lowpass(v, dt), sosfiltfilt(butter(2, 8.0, fs=1 / dt, output="sos"), v))


def test_ball_angle_sign_matches_the_model():
    """Eq. (2) with G = 1: l phiddot + g phi = -xddot holds for the rig's signals as recorded."""
    tr = load_trial(next(p for p in bundled_trials(3) if p.name.endswith("trial_3.csv")))
    c = tr.columns
    moving = c["Pendulum_Angle"] != 0
    lhs = 0.5 * c["Pendulum_AngularAcc"][moving] + 9.81 * c["Pendulum_Angle"][moving]
    coef = np.linalg.lstsq(c["Cart_Acc_X"][moving, None], lhs, rcond=None)[0][0]
    assert coef == pytest.approx(-1.0, abs=0.02)
    m = model_coordinates(tr)
    np.testing.assert_array_equal(m["phi"], c["Pendulum_Angle"])
    assert m["x"][0] == pytest.approx(-0.244, abs=0.005) and abs(m["x"][-1]) < 0.005


def test_real_trials_align_and_peak_ratios(capsys):
    assert analysis_main(["human", *map(str, bundled_trials(3) + bundled_trials(4))]) == 0
    out = capsys.readouterr().out
    assert out.count("EF_09Jul2019") == 8
    # Per-participant summary: n trials, two-peak share (ours, Bazzi's), median ratio.
    assert [ln.split()[:5] for ln in out.splitlines() if ln.startswith("S1 ")] == [
        ["S1", "3", "4", "1.00", "1.00"], ["S1", "4", "4", "1.00", "1.00"]]
    from analysis.pipeline import analyse_human

    hs = analyse_human(bundled_trials(3) + bundled_trials(4))
    ratios = [r["peak_ratio"] for r in hs.rows]
    assert all(r is not None for r in ratios)
    # This participant's ratios lie around 1.0-1.2 (issue 4); the widest of the 8 is 1.48.
    assert 1.0 <= np.median(ratios) <= 1.2 and all(0.8 < r < 1.6 for r in ratios)
    # Trimmed files were cut 0.5 s before a raw |v| > 0.02 onset; ours is on the filtered speed.
    trimmed = [r["onset_s"] for r in hs.rows if not r["file"].endswith("14-20-29_trial_3.csv")]
    assert all(0.45 < o < 0.52 for o in trimmed)
    complete = next(r for r in hs.rows if r["file"].endswith("14-20-29_trial_3.csv"))
    assert abs(complete["onset_s"] - 2.873) < 0.03     # SOURCE.md: t_on = 2.87269 s (raw rule)
    assert all(r["block"] == (3 if "14-20-29" in r["file"] else 4) for r in hs.rows)


def test_human_cli_reports_bad_file_and_keeps_the_others(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text(bundled_trials(3)[0].read_text().replace("Cart_Vel_X", "Velocity"))
    out = tmp_path / "h.json"
    code = analysis_main(["human", str(bundled_trials(3)[1]), str(bad), "--json", str(out)])
    assert code == 1
    assert "bad.csv: missing columns" in capsys.readouterr().err
    data = json.loads(out.read_text())
    assert len(data["trials"]) == 1 and len(data["errors"]) == 1


def test_compare_cli_end_to_end(tmp_path, config, capsys):
    """A recording written by the graph (single process, 3 runs) against the block-3 trials."""
    from cupball_bringup.launch import run_graph

    bag = run_graph(tmp_path / "full_b3", "full", 3, 3, 0, single_process=True).bag_dir
    out = tmp_path / "cmp"
    assert analysis_main(["compare", "--recordings", str(bag), "--human", *map(str, bundled_trials(3)),
                          "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    sc = s["scenarios"][0]
    assert sc["internal_model"] == "full" and sc["n_runs"] == 3 and sc["rmse"]["x"]["n"] == 4
    assert all(np.isfinite(sc["rmse"][v]["mean"]) for v in ("x", "xdot", "phi", "phidot"))
    pop = s["population"]["3"]
    assert pop["participants"]["S1"]["n_trials"] == 4 and pop["n_common"] == sc["n_common"]
    assert pop["participants"]["S1"]["model"]["nrmse"]["x"]["mean"] == pytest.approx(sc["nrmse"]["x"]["mean"])
    for f in ("fig3_trials.png", "fig4_errors.png", "fig5_velocity.png", "fig6_peak_ratios.png",
              "fig3_population.png", "fig4_population.png", "fig6_population.png",
              "scenarios.csv", "per_trial_rmse.csv"):
        assert (out / f).stat().st_size > 0
    # Never overwrites: a second run into the same folder is refused.
    assert analysis_main(["compare", "--recordings", str(bag), "--human", str(bundled_trials(3)[0]),
                          "--out", str(out)]) == 2
    # A recording without the expected topics is named, the rest still analysed.
    empty = tmp_path / "notabag"
    empty.mkdir()
    assert analysis_main(["compare", "--recordings", str(bag), str(empty), "--human", str(bundled_trials(3)[0]),
                          "--out", str(tmp_path / "cmp2")]) == 1
    assert "notabag: no .mcap file" in capsys.readouterr().err


def test_recording_without_loop_topics_is_named(tmp_path):
    from analysis.pipeline import analyse_recording
    from cupball_core.recording import RecordingError, RecordingWriter

    w = RecordingWriter(tmp_path / "clock_only", {"/clock": "rosgraph_msgs/msg/Clock"}, {"dt_s": 0.01})
    w.write("/clock", b"\x00\x01\x00\x00" + (0).to_bytes(4, "little") + (0).to_bytes(4, "little"))
    w.close(complete=True)
    with pytest.raises(RecordingError, match=r"clock_only_0.mcap: not a cupball recording, missing topics"):
        analyse_recording(tmp_path / "clock_only")
