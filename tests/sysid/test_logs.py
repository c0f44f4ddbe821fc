"""Bad input gives a clear error naming the file and the row; good input of each kind reads."""
import json
import re
import shutil

import numpy as np
import pytest

from frankctl.params import load_params
from frankctl.sysid.errors import DataError, LogError
from frankctl.sysid.fit import FitOptions, fit, parse_fit_names
from frankctl.sysid.logs import check_robot, read_log

from .conftest import FIT, FRANK, excite_custom

HEADER = "t,m_contact,m_theta,m_L,m_La,u_leg,u_hip"


def _csv(path, rows, header=HEADER, comments=()):
    path.write_text("".join(f"# {c}\n" for c in comments) + header + "\n" + "".join(rows))
    return path


def _rows(n=5):
    return [f"{0.001 * i},0,0.0,0.543,0.02,1.0,0.0\n" for i in range(n)]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A short bench-only excitation run (flight SEA data, no stance)."""
    return excite_custom(tmp_path_factory.mktemp("logs") / "bench", [{"kind": "bench", "duration_s": 1.0}])


def test_user_csv_reads(tmp_path):
    log = read_log(_csv(tmp_path / "a.csv", _rows(), comments=["frankctl sysid log", "plant_params_hash: abc"]))
    assert log.plant_params_hash == "abc" and log.run_dir is None
    assert len(log.arrays.t) == 5 and log.arrays.line[0] == 4  # two comments, header, first row
    assert np.all(log.arrays.step == 0) and np.all(log.arrays.held == 0)


def test_phase_column_stands_in_for_m_contact(tmp_path):
    log = read_log(_csv(tmp_path / "a.csv", _rows(), header=HEADER.replace("m_contact", "phase")))
    assert log.contact_column == "phase"


def test_missing_columns(tmp_path):
    p = _csv(tmp_path / "a.csv", ["0,0,0.5\n"], header="t,m_theta,m_L")
    with pytest.raises(LogError, match=r"a\.csv: line 1 \(header\): missing column\(s\) m_La, u_leg, u_hip, m_contact"):
        read_log(p)


def test_time_not_increasing(tmp_path):
    rows = _rows(6)
    rows[3] = "0.001,0,0.0,0.543,0.02,1.0,0.0\n"
    with pytest.raises(LogError, match=r"a\.csv: row 4 \(line 5\): time is not increasing \(t = 0\.001 after t = 0\.002"):
        read_log(_csv(tmp_path / "a.csv", rows))


def test_nan(tmp_path):
    rows = _rows(6)
    rows[2] = "0.002,0,0.0,nan,0.02,1.0,0.0\n"
    with pytest.raises(LogError, match=r"a\.csv: row 3 \(line 4\): m_L is nan"):
        read_log(_csv(tmp_path / "a.csv", rows))


def test_not_a_number_and_bad_contact_and_field_count(tmp_path):
    rows = _rows(4)
    rows[1] = "0.001,0,zero,0.543,0.02,1.0,0.0\n"
    with pytest.raises(LogError, match=r"row 2 \(line 3\): m_theta = 'zero' is not a number"):
        read_log(_csv(tmp_path / "a.csv", rows))
    rows = _rows(4)
    rows[2] = "0.002,0.5,0.0,0.543,0.02,1.0,0.0\n"
    with pytest.raises(LogError, match=r"row 3 \(line 4\): m_contact = 0\.5, expected 0 or 1"):
        read_log(_csv(tmp_path / "b.csv", rows))
    rows = _rows(4)
    rows[1] = "0.001,0,0.0,0.543,0.02,1.0,0.0,7\n"
    with pytest.raises(LogError, match=r"row 2 \(line 3\): 8 fields, the header has 7"):
        read_log(_csv(tmp_path / "c.csv", rows))


def test_empty_and_header_only_and_missing(tmp_path):
    (tmp_path / "e.csv").write_text("")
    with pytest.raises(LogError, match="e.csv: empty file"):
        read_log(tmp_path / "e.csv")
    with pytest.raises(LogError, match=r"h.csv: no data rows after the header \(line 1\)"):
        read_log(_csv(tmp_path / "h.csv", []))
    with pytest.raises(LogError, match="nope.csv: no such file"):
        read_log(tmp_path / "nope.csv")
    (tmp_path / "run").mkdir()
    with pytest.raises(LogError, match="run: a run directory needs trace.csv"):
        read_log(tmp_path / "run")


def test_truncated_last_line_is_dropped_with_a_note(tmp_path):
    log = read_log(_csv(tmp_path / "a.csv", _rows(5) + ["0.005,0,0.0"]))
    assert len(log.arrays.t) == 5 and "incomplete" in log.notes[0]


def test_run_dir_identity(small_run, prior):
    log = read_log(small_run)
    assert log.run_dir == small_run and log.plant_params_hash == prior.params_hash()
    assert log.plant_params == prior
    assert read_log(small_run / "trace.csv").run_dir == small_run
    assert check_robot([log], prior, "frank.yaml", FIT) == []


def test_altered_run_dir(small_run, tmp_path):
    bad = tmp_path / "altered"
    shutil.copytree(small_run, bad)
    meta = json.loads((bad / "metadata.json").read_text())
    meta["plant_params_hash"] = "0123456789ab"
    (bad / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(LogError, match="metadata.json says plant_params_hash 0123456789ab.*altered"):
        read_log(bad)


def test_log_from_a_different_robot(tmp_path, small_run, prior):
    other = excite_custom(tmp_path / "heavy", [{"kind": "bench", "duration_s": 0.3}], scale={"m_e": 1.1, "k": 1.2})
    log = read_log(other)
    msg = r"heavy/trace.csv: recorded on a different robot \(plant params hash \w+\) than frank.yaml .*m_e = 7\.821"
    with pytest.raises(LogError, match=msg):
        check_robot([log], prior, "frank.yaml", FIT)
    # k differs too, but it is being fitted; m_e fitted as well makes the log acceptable
    check_robot([log], prior, "frank.yaml", FIT + ["m_e"])
    check_robot([log], prior, "frank.yaml", FIT, allow_mismatch=True)
    with pytest.raises(LogError, match=r"than .*bench/trace.csv .*; fit one robot's logs at a time"):
        check_robot([read_log(small_run), log], prior, "frank.yaml", FIT + ["m_e"])


def test_user_csv_from_another_robot(tmp_path, prior):
    log = read_log(_csv(tmp_path / "a.csv", _rows(), comments=["plant_params_hash: 0123456789ab"]))
    with pytest.raises(LogError, match=r"a\.csv: recorded on robot 0123456789ab, but frank.yaml is"):
        check_robot([log], prior, "frank.yaml", FIT)
    ok = read_log(_csv(tmp_path / "b.csv", _rows(), comments=[f"plant_params_hash: {prior.params_hash()}"]))
    check_robot([ok], prior, "frank.yaml", FIT)


def test_too_little_data_for_the_chosen_parameters(small_run, prior):
    arrays = [read_log(small_run).arrays]
    with pytest.raises(DataError, match=r"too little data for b2: it acts in stance L, .*bench/trace.csv give\(s\) "
                                        r"0 stance sample\(s\).*drops onto the leg"):
        fit(arrays, prior, ["gamma", "b2"], FitOptions())
    with pytest.raises(DataError, match="too little data for b3"):
        fit(arrays, prior, ["b3"], FitOptions())


def test_too_short(tmp_path, prior):
    log = read_log(_csv(tmp_path / "a.csv", _rows(20)))
    with pytest.raises(DataError, match=r"a\.csv: no usable data: every single-phase segment is shorter than 30"):
        fit([log.arrays], prior, ["gamma"], FitOptions())


def test_fit_names():
    assert parse_fit_names("k, gamma,k") == ["k", "gamma"]
    with pytest.raises(DataError, match="unknown parameter"):
        parse_fit_names("k,kk")
    with pytest.raises(DataError, match="no parameter names"):
        parse_fit_names(" , ")


def test_parameter_outside_the_dynamics(small_run, prior):
    with pytest.raises(DataError, match="u_max does not enter the equations of motion"):
        fit([read_log(small_run).arrays], prior, ["gamma", "u_max"], FitOptions())


def test_frank_yaml_hash_is_stable():
    assert re.fullmatch(r"[0-9a-f]{12}", load_params(FRANK).params_hash())
