"""The laser sweep CSV parser: what it accepts, and that every refusal names the file, line and field."""

import pytest

from rigcal.devices.simulated.gauge import VirtualGaugeRig, simulate_sweep, sweep_to_csv
from rigcal.formats.errors import FormatError, SweepTooLargeError
from rigcal.formats.sweep_csv import COLUMNS, parse_sweep_csv

HEADER = ",".join(COLUMNS)


def rows_text(per_axis: int = 3) -> str:
    """A small valid sweep: `per_axis` rows along each of X, Y, Z."""
    lines = [HEADER]
    for k, axis in enumerate("XYZ"):
        for i in range(per_axis):
            pos = [0.0, 0.0, 0.0]
            pos[k] = 100.0 * i
            lines.append(f"{axis},{pos[0]},{pos[1]},{pos[2]},{i}.5,-{i}.25,1e-3")
    return "\n".join(lines) + "\n"


def refusal(text: str | bytes, file: str = "sweep.csv") -> FormatError:
    """The error a sweep is refused with: a format error (not a size limit), naming the place in the file."""
    data = text.encode() if isinstance(text, str) else text
    with pytest.raises(FormatError) as info:
        parse_sweep_csv(data=data, file=file)
    assert type(info.value) is FormatError
    return info.value


def test_a_simulated_sweep_parses_to_its_rows():
    rows = simulate_sweep(rig=VirtualGaugeRig(seed=3))
    parsed = parse_sweep_csv(data=sweep_to_csv(rows).encode(), file="sim.csv")
    assert len(parsed) == 75 and [p.axis for p in parsed] == [r["axis"] for r in rows]
    assert parsed[0].line == 2 and parsed[-1].line == 76
    assert parsed[30].u_um == pytest.approx(rows[30]["u_um"], abs=1e-4)
    record = parsed[30].to_record(index=30)
    assert set(record) == {"index", *COLUMNS} and (record["index"], record["axis"]) == (30, "Y")


def test_bom_crlf_spaces_blank_lines_and_trailing_commas_are_tolerated():
    text = rows_text().replace("\n", "\r\n").replace(",", " , ")
    lines = text.split("\r\n")
    lines.insert(3, "")
    lines[4] += ",,"
    data = b"\xef\xbb\xbf" + "\r\n".join(lines).encode()
    parsed = parse_sweep_csv(data=data, file="excel.csv")
    assert len(parsed) == 9 and parsed[2].line == 5, "blank lines are counted in the line numbers"


@pytest.mark.parametrize("text, line, field, words", [
    ("axis,x,y,z,u,v,w\nX,0,0,0,0,0,0\n", 1, "x_um", "header"),
    ("axis,x_um,y_um,z_um,u_um,v_um\nX,0,0,0,0,0\n", 1, "w_um", "nothing"),
    (HEADER + ",t_s\nX,0,0,0,0,0,0,0\n", 1, "t_s", "unexpected"),
    (HEADER + "\nX,0,0,0,0,0,0\nQ,0,0,0,0,0,0\n", 3, "axis", "'Q'"),
    (HEADER + "\nx,0,0,0,0,0,0\n", 2, "axis", "'x'"),
    (HEADER + "\nX,0,0,0,0,0,0\nX,0,0,zero,0,0,0\n", 3, "z_um", "'zero'"),
    (HEADER + "\nX,0,0,0,0,nan,0\n", 2, "v_um", "finite"),
    (HEADER + "\nX,0,0,0,0,0,inf\n", 2, "w_um", "finite"),
    (HEADER + "\nX,0,0,0,0,0,1_000\n", 2, "w_um", "finite"),
    (HEADER + "\nX,0,0,0,0,,0\n", 2, "v_um", "finite"),
    (HEADER + "\nX,0,0,0,0,0\n", 2, "w_um", "missing"),
    (HEADER + "\nY,0,0\n", 2, "z_um", "missing"),
])
def test_bad_cells_name_the_line_and_the_column(text, line, field, words):
    error = refusal(text)
    assert (error.file, error.line, error.field) == ("sweep.csv", line, field)
    assert f"line {line}" in error.message and words in error.message


def test_an_extra_cell_names_its_line():
    error = refusal(HEADER + "\nX,0,0,0,0,0,0,9\n")
    assert (error.line, error.field) == (2, None) and "unexpected '9'" in error.message


@pytest.mark.parametrize("data, field", [(b"", "file"), (b"\n\n  \n", "file"), ((HEADER + "\n").encode(), "file")])
def test_an_empty_file_or_one_without_rows_is_refused(data, field):
    error = refusal(data)
    assert error.field == field and error.file == "sweep.csv"


def test_each_axis_needs_three_points():
    text = "\n".join(line for line in rows_text().splitlines() if not line.startswith("Z,0.0,0.0,200"))
    error = refusal(text)
    assert error.field == "axis" and "axis Z has 2 point(s)" in error.message


def test_not_utf8_and_binary_files_are_refused_with_their_line():
    error = refusal(HEADER.encode() + b"\nX,0,0,0,\xff,0,0\n")
    assert error.line == 2 and "UTF-8" in error.message
    error = refusal(HEADER.encode() + b"\n\x00\x01")
    assert error.line == 2 and "NUL" in error.message


def test_unbalanced_quotes_are_refused():
    error = refusal(HEADER + '\nX,"0,0,0,0,0,0\n')
    assert error.line is not None and "CSV" in error.message


def test_too_many_rows_are_refused_as_too_large():
    with pytest.raises(SweepTooLargeError) as info:
        parse_sweep_csv(data=rows_text(per_axis=5).encode(), file="big.csv", max_rows=10)
    assert (info.value.file, info.value.line) == ("big.csv", 12)
