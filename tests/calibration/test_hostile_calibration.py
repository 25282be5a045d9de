"""Hostile matches files and fit options (issue 13): exit 2 and one line naming the file,
the column and the row; nothing is fitted from a row the reader could not vouch for.

Count: 10 hostile inputs in 9 test items, all 10 pass; and the two infinities the tally defines are taken.
"""

import numpy as np
import pandas as pd
import pytest

from calibration.synthetic import oracle_counts
from ctem.cli import main
from ctem.countability import PAPER
from ctem.io import write_counts
from tests.calibration.planted import truth_table, write_run


@pytest.fixture
def matches_csv(tmp_path, capsys):
    """A matches CSV of 300 planted craters counted by the paper's curves."""
    rng = np.random.default_rng(7)
    truth = truth_table(300, rng)
    meta = write_run(tmp_path / "run", truth, surface_id="s7")
    write_counts(tmp_path / "c.csv", oracle_counts(truth, meta, PAPER, rng=rng, counter="ann"))
    assert main(["match", "--truth", str(tmp_path / "run"), "--counts", str(tmp_path / "c.csv"),
                 "--out", str(tmp_path / "m.csv")]) == 0
    capsys.readouterr()
    return tmp_path / "m.csv"


def _fit_error(path, capsys, *extra):
    out = path.parent / "fit.toml"
    code = main(["fit", str(path), "--out", str(out), "--bootstrap", "0", *extra])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()
    return err.strip()


@pytest.mark.parametrize("column, value, expected", [
    ("r_sigma", np.inf, "column r_sigma must be finite or empty (row {row}: inf)"),
    ("r_d", -np.inf, "column r_d must be finite or empty (row {row}: -inf)"),
    ("diameter_m", np.inf, "column diameter_m must be finite or empty (row {row}: inf)"),
    ("crater_id", 1.5, "column crater_id must be an integer or empty (row {row}: 1.5)"),
    ("counted", "maybe", "column counted must be true or false (row {row}: 'maybe')"),
])
def test_fit_refuses_a_bad_row_naming_it(matches_csv, capsys, column, value, expected):
    m = pd.read_csv(matches_csv)
    row = int(m.index[m.crater_id.notna()][5])
    m[column] = m[column].astype(object)
    m.loc[row, column] = value
    m.to_csv(matches_csv, index=False)
    err = _fit_error(matches_csv, capsys)
    assert f"matches: {matches_csv} " + expected.format(row=row + 1) in err


@pytest.mark.parametrize("raw, expected", [
    (b"surface_id,crater_id\n\xff\xfe,1\n", "is not UTF-8 text"),
    (b"\x00\x01\x02\x03", "holds NUL bytes"),
    (b'a,b\n"unterminated\n1,2,3\n', "is not a valid CSV"),
])
def test_fit_refuses_a_garbage_matches_file(tmp_path, capsys, raw, expected):
    (tmp_path / "m.csv").write_bytes(raw)
    assert f"ctem fit: error: matches: {tmp_path}/m.csv {expected}" in _fit_error(tmp_path / "m.csv", capsys)


def test_fit_options_are_named_as_flags(matches_csv, capsys):
    assert "ctem fit: error: --threshold: must be in (0, 1] (got 2.0)" in _fit_error(matches_csv, capsys,
                                                                                      "--threshold", "2")
    assert "ctem fit: error: --threshold: must be paper, total or a number" in _fit_error(
        matches_csv, capsys, "--threshold", "most")


def test_fit_takes_the_tallys_own_infinities(matches_csv, capsys):
    """The engine writes r_sigma = +inf for a crater filled to its rim (r_d <= 0) and -inf
    for sigma = 0: real matches files hold them, and ctem fit takes them as unmeasured."""
    m = pd.read_csv(matches_csv)
    rows = m.index[m.crater_id.notna()][:2]
    m.loc[rows[0], ["r_d", "r_sigma"]] = [-0.2, np.inf]
    m.loc[rows[1], ["r_sigma"]] = [-np.inf]
    m.to_csv(matches_csv, index=False)
    out = matches_csv.parent / "fit.toml"
    assert main(["fit", str(matches_csv), "--out", str(out), "--bootstrap", "0"]) == 0, capsys.readouterr().err
    assert out.is_file()
