"""Honest inputs: every CSV `identify` cannot use honestly is refused with one `error:` line
naming what and where (the file's line, the columns found), exit status 2, no traceback;
what it can use with a caveat (Latin-1, millisecond-looking time) it reads and says so."""

import numpy as np
import pytest

from pt326_identification.identification import identify
from pt326_identification.identification.csv_reader import CsvColumns
from pt326_identification.identification.recorded_data import load_recording

TS = 0.5


def staircase_rows(n=120, step_at=10):
    """A first-order response to one step, as rows t, u, y."""
    t = np.arange(n) * TS
    u = np.where(np.arange(n) >= step_at, 2.0, 0.0)
    y = 20 + 3 * np.where(t >= step_at * TS, -np.expm1(-(t - step_at * TS) / 5.0), 0.0)
    return t, u, y


def csv_text(header, rows):
    return header + "\n" + "\n".join(",".join(f"{v:g}" for v in r) for r in rows) + "\n"


def refused(tmp_path, capsys, content, *args, binary=False):
    path = tmp_path / "rec.csv"
    if binary:
        path.write_bytes(content)
    else:
        path.write_text(content)
    status = identify.main([str(path), *args])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def good_rows():
    t, u, y = staircase_rows()
    return list(zip(t, u, y))


def test_index_columns_are_refused_listing_the_names_found(tmp_path, capsys):
    # a real lab log: two index columns first, then Time, T1, T2, Q1
    rows = [(i, i, t, y, y, u) for i, (t, u, y) in enumerate(good_rows())]
    err = refused(tmp_path, capsys, csv_text(",Unnamed: 0,Time,T1,T2,Q1", rows))
    assert "no column is the input by name" in err
    assert "1: '(column 1, no name)', 2: 'Unnamed: 0', 3: 'Time', 4: 'T1'" in err
    assert "--input NAME or NUMBER" in err


def test_columns_chosen_by_name_or_number_give_the_model(tmp_path, capsys):
    rows = [(i, i, t, y, y + 1, u) for i, (t, u, y) in enumerate(good_rows())]
    path = tmp_path / "lab.csv"
    path.write_text(csv_text("idx,Unnamed: 0,Time,T1,T2,Q1", rows))
    out = tmp_path / "m.yaml"
    assert identify.main([str(path), "--time", "Time", "--input", "6", "--output", "T1",
                          "--model", "fopdt", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "columns: time 'Time', input 'Q1', output 'T1'" in text
    import yaml
    region = yaml.safe_load(out.read_text())["regions"][0]
    assert region["K"] == pytest.approx(1.5, rel=1e-3) and region["tau"] == pytest.approx(5.0,
                                                                                          rel=1e-3)


def test_ambiguous_columns_are_refused(tmp_path, capsys):
    rows = [(t, u, u, y) for t, u, y in good_rows()]
    err = refused(tmp_path, capsys, csv_text("t,u_heater,u_fan,y", rows))
    assert "several columns are the input by name" in err and "'u_fan'" in err


def test_latin1_header_is_read_and_said(tmp_path, capsys):
    path = tmp_path / "old_logger.csv"
    body = csv_text("Zeit [s],Heizung [V],Temperatur [°C]", good_rows())
    path.write_bytes(body.encode("latin-1"))
    assert identify.main([str(path), "--model", "fopdt"]) == 0
    out = capsys.readouterr().out
    assert "not UTF-8 (byte" in out and "read as Latin-1" in out
    assert "(V -> °C)" in out  # the units, from the header


def test_a_binary_file_is_refused(tmp_path, capsys):
    err = refused(tmp_path, capsys, b"\x89PNG\r\n\x1a\n\x00\x00\x00", binary=True)
    assert "not a text file" in err


@pytest.mark.parametrize("mutate,message", [
    (lambda r: r[:40] + [(r[38][0], *r[40][1:])] + r[41:], "line 42: time goes backwards"),
    (lambda r: r[:40] + [(r[39][0], *r[40][1:])] + r[41:], "line 42: time repeats"),
    (lambda r: r[:40] + [(r[i][0] + 10, *r[i][1:]) for i in range(40, len(r))],
     "line 42: irregular sampling"),
])
def test_bad_time_is_refused_with_its_line(tmp_path, capsys, mutate, message):
    err = refused(tmp_path, capsys, csv_text("t,u,y", mutate(good_rows())))
    assert message in err


def test_empty_fields_ragged_rows_and_words_are_refused_with_their_line(tmp_path, capsys):
    lines = csv_text("t,u,y", good_rows()).splitlines()
    empty = lines[:]
    empty[5] = "2,0,"
    assert "line 6: empty field in column 'y'" in refused(tmp_path, capsys, "\n".join(empty))
    ragged = lines[:]
    ragged[7] = ragged[7] + ",3"
    assert "line 8 has 4 fields, the header 3" in refused(tmp_path, capsys, "\n".join(ragged))
    word = lines[:]
    word[9] = "4.0,0,hot"
    assert "line 10: 'hot' in column 'y' is not a number" in refused(tmp_path, capsys,
                                                                     "\n".join(word))
    nan = lines[:]
    nan[11] = "5.0,0,nan"
    assert "line 12: non-finite value 'nan'" in refused(tmp_path, capsys, "\n".join(nan))


def test_a_constant_output_is_refused(tmp_path, capsys):
    rows = [(t, u, 30.0) for t, u, _ in good_rows()]
    err = refused(tmp_path, capsys, csv_text("t,u,y", rows))
    assert "the output 'y' is constant (30)" in err and "nothing to identify" in err


def test_a_constant_input_is_refused(tmp_path, capsys):
    rows = [(t, 1.0, y) for t, _, y in good_rows()]
    err = refused(tmp_path, capsys, csv_text("t,u,y", rows), "--method", "steps")
    assert "never steps" in err


@pytest.mark.parametrize("content,message", [
    ("", "empty: no rows"),
    ("t,u,y\n", "a header and no data rows"),
    ("t,u,y\n" + "\n".join(f"{k * 0.1},1,2" for k in range(5)), "5 data rows; need at least 10"),
])
def test_too_little_data_is_refused(tmp_path, capsys, content, message):
    assert message in refused(tmp_path, capsys, content)


def test_bad_options_are_refused_naming_them(tmp_path, capsys):
    path = tmp_path / "rec.csv"
    path.write_text(csv_text("t,u,y", good_rows()))
    for args, message in [(["--input", "9"], "--input 9: the file has columns 1-3"),
                          (["--output", "Temp"], "--output 'Temp': no column of that name"),
                          (["--start", "50", "--end", "10"], "--start 50 must be before --end"),
                          (["--start", "1000"], "0 samples within --start/--end"),
                          (["--decimate", "0"], "--decimate must be a whole number"),
                          (["--model", "auto", "fopdt"], "--model auto cannot be combined")]:
        assert identify.main([str(path), *args]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (args, err)


def test_millisecond_time_is_warned_and_the_unit_option_fixes_it(tmp_path, capsys):
    t, u, y = staircase_rows()
    path = tmp_path / "ms.csv"
    path.write_text(csv_text("t_ms,u,y", zip(t * 1000, u, y)))  # 500 ms samples
    record = load_recording(path)
    assert record.sample_time == 500 and any("looks like milliseconds" in w
                                             for w in record.warnings)
    fixed = load_recording(path, columns=CsvColumns(time_unit="ms"))
    assert fixed.sample_time == pytest.approx(0.5) and not fixed.warnings


def test_times_are_reported_as_in_the_file_and_a_window_cuts(tmp_path, capsys):
    t, u, y = staircase_rows()
    path = tmp_path / "late.csv"
    path.write_text(csv_text("t,u,y", zip(t + 1000.0, u, y)))
    assert identify.main([str(path), "--model", "fopdt", "--start", "1002"]) == 0
    out = capsys.readouterr().out
    assert "t 1002..1059.5 s" in out and "window 1002..1059.5 s" in out
    assert "theta 0 " in out or "e^(" not in out.split("G_I(s) =")[1].splitlines()[0]
