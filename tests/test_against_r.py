"""clapview's factor analysis and its diagnostics against R's psych: psych::fa
(fm = "pa", rotate = "varimax"), psych::KMO and psych::cortest.bartlett on two seeded
synthetic data sets, one shaped like experiment 1 at one magnitude (9 participants x 10
conditions = 90 sheets), one like experiment 2 (33 x 4 = 132). R's answers are stored in
tests/fixtures/r (made by crosscheck.R there, with the versions in versions.csv); where
Rscript and psych are installed the test runs R again and compares with them too."""

import csv
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_analysis import matched
from test_paper_tables import exp2_rows, ruled_rows

from clapview.analysis import diagnostics
from clapview.analysis.statistics import factor_analysis

FIXTURES = Path(__file__).parent / "fixtures" / "r"
DATA_SETS = ("exp1_medium", "exp2")
TOLERANCE = 1e-3
# psych's rotate = "varimax" is stats::varimax at its default eps = 1e-5, which stops short
# of the optimum by a few 1e-3 on the experiment-2 set (5.5e-3 seen); run to convergence
# (crosscheck.R's *_loadings_converged.csv) it agrees with clapview within TOLERANCE
PSYCH_DEFAULT_TOLERANCE = 1e-2


def wide(rows):
    """sheets x 19 scores, sheets in (participant, magnitude, condition) order."""
    sheets = {}
    for participant, _, magnitude, condition, _, item, score in rows:
        sheets.setdefault((participant, magnitude, condition), {})[item] = score
    return np.array([[items[i] for i in range(1, 20)] for _, items in sorted(sheets.items())])


def data_set(name):
    if name == "exp1_medium":
        return wide([r for r in ruled_rows() if r[2] == "medium"])
    return wide(exp2_rows())


def read_table(path):
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def read_loadings(path):
    rows = read_table(path)
    factors = [k for k in rows[0] if k != ""]
    return np.array([[float(row[k]) for k in factors] for row in rows])


def r_answers(folder, name):
    summary = read_table(folder / f"{name}_summary.csv")
    [overall] = read_table(folder / f"{name}_overall.csv")
    return (read_loadings(folder / f"{name}_loadings.csv"),
            read_loadings(folder / f"{name}_loadings_converged.csv"),
            np.array([float(row["communality"]) for row in summary]),
            np.array([float(row["msa"]) for row in summary]),
            {k: float(v) for k, v in overall.items()})


@pytest.mark.parametrize("name", DATA_SETS)
def test_the_stored_data_sets_are_the_seeded_ones(name):
    stored = np.loadtxt(FIXTURES / f"{name}_data.csv", delimiter=",", skiprows=1)
    assert np.array_equal(stored, data_set(name))


def compare(name, folder):
    scores = data_set(name)
    psych_default, converged, communalities, msa, overall = r_answers(folder, name)
    solution = factor_analysis(scores, list(range(1, 20)))
    assert solution.loadings.shape == converged.shape == (19, int(overall["n_factors"]))
    ours = solution.loadings
    assert np.max(np.abs(matched(ours, converged) - ours)) < TOLERANCE  # up to sign, order
    assert np.max(np.abs(matched(ours, psych_default) - ours)) < PSYCH_DEFAULT_TOLERANCE
    assert np.max(np.abs(solution.communalities - communalities)) < TOLERANCE
    r = np.corrcoef(scores, rowvar=False)
    kmo, per_item = diagnostics.kmo(r)
    assert abs(kmo - overall["kmo"]) < TOLERANCE and np.max(np.abs(per_item - msa)) < TOLERANCE
    bartlett = diagnostics.bartlett(r, len(scores))
    assert bartlett["chi2"] == pytest.approx(overall["chi2"], rel=1e-6)
    assert bartlett["df"] == overall["df"]
    assert bartlett["p"] == pytest.approx(overall["p"], rel=1e-6, abs=1e-300)


@pytest.mark.parametrize("name", DATA_SETS)
def test_clapview_agrees_with_the_stored_psych_answers(name):
    compare(name, FIXTURES)


def test_clapview_agrees_with_psych_run_now(tmp_path):
    if not shutil.which("Rscript"):
        pytest.skip("Rscript is not installed (Debian: apt-get install r-base-core r-cran-psych)")
    for name in DATA_SETS:
        shutil.copy(FIXTURES / f"{name}_data.csv", tmp_path)
    done = subprocess.run(["Rscript", str(FIXTURES / "crosscheck.R"), *DATA_SETS],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    if "there is no package called" in done.stderr:
        pytest.skip("R's psych is not installed (Debian: apt-get install r-cran-psych)")
    assert done.returncode == 0, done.stderr
    for name in DATA_SETS:
        compare(name, tmp_path)
