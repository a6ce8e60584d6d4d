"""Human trial loader on the bundled real files and on broken copies of them."""
import numpy as np
import pytest

from analysis.human import HumanDataError, bundled_trials, load_trial


def test_complete_file_loads_with_metadata():
    f = next(p for p in bundled_trials(3) if p.name.endswith("trial_3.csv"))
    tr = load_trial(f)
    assert len(tr.t_s) == 465 and len(tr.columns) == 11          # SOURCE.md: 465 data rows
    assert tr.t_s[0] == 0.0 and np.all(np.diff(tr.t_s) > 0)
    assert tr.number("targetTime") == 1.4 and tr.number("StartToTargetDistance") == 0.25
    assert tr.number("TrialNumber") == 3 and tr.metadata["DiscreteTask"] == "32"
    assert tr.metadata["PerturbationDirection"] == "N/A"          # the unit holds a comma
    steps = np.diff(tr.t_s)
    assert 0.0103 <= np.median(steps) <= 0.0111                  # ~91-92 Hz, jittered


@pytest.mark.parametrize("block, rows", [(3, {4: 243, 5: 263, 11: 239}), (4, None)])
def test_trimmed_files_load_by_column_name(block, rows):
    for f in bundled_trials(block):
        tr = load_trial(f)
        assert set(tr.columns) >= {"Time", "Cart_Pos_X", "Cart_Vel_X", "Pendulum_Angle", "Pendulum_AngularVel"}
        n = int(tr.metadata["TrialNumber"])
        if rows and n in rows:
            assert len(tr.t_s) == rows[n]                        # SOURCE.md row counts
    assert len(bundled_trials(block)) == 4


def _broken(tmp_path, edit):
    src = bundled_trials(3)[0].read_text()
    f = tmp_path / "broken.csv"
    f.write_text(edit(src))
    return f


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("Cart_Vel_X", "Cart_Speed"), "missing columns \\['Cart_Vel_X'\\]"),
    (lambda s: "", "no column-name line"),
    (lambda s: s[: s.index("\n(s),") + 45], "fields, expected"),   # cut inside a data row
    (lambda s: s.replace("\n2.", "\nnan_", 1), "not a number|NaN"),
])
def test_bad_files_name_file_and_problem(tmp_path, edit, message):
    f = _broken(tmp_path, edit)
    with pytest.raises(HumanDataError, match=message) as err:
        load_trial(f)
    assert "broken.csv" in str(err.value)


def test_non_increasing_time_is_rejected(tmp_path):
    lines = bundled_trials(3)[0].read_text().split("\n")
    i = next(k for k, l in enumerate(lines) if l.startswith("(s)")) + 3
    lines[i], lines[i + 1] = lines[i + 1], lines[i]
    f = tmp_path / "swapped.csv"
    f.write_text("\n".join(lines))
    with pytest.raises(HumanDataError, match="swapped.csv: Time is not increasing"):
        load_trial(f)
