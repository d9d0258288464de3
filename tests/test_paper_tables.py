"""The paper's section 4 in its form: per-magnitude analyses, the key-pair
rule, tables 3, 4 and 6 built from them, the diagnostics."""

import numpy as np
import pytest
from test_analysis import write_csv

from clapview.analysis import diagnostics, paper_tables, ratings
from clapview.analysis.analyses import TARGETS, analyses
from clapview.model.conditions import CONDITION_IDS

# the first factor's pairs (the largest block, so it is the first after rotation), with
# per magnitude those that load on it strongly (weight 0.97, the rest 0.6): the rule should
# pick 12 and 17 only (strong at both medium and large), not 11 (medium only), 13 (large
# only) or 3 (small only)
FIRST = (3, 5, 7, 9, 11, 12, 13, 14, 15, 16, 17)
STRONG = {"small": {3: 0.97}, "medium": {12: 0.97, 17: 0.97, 11: 0.97},
          "large": {12: 0.97, 17: 0.97, 13: 0.97}}
SECOND = (1, 2, 4, 6)  # and a second and a third factor on the rest


def ruled_rows(participants=9, seed=7):
    """Experiment 1 shaped sheets whose strong first-factor pairs differ by magnitude
    (STRONG); the condition moves the first factor."""
    rng = np.random.default_rng(seed)
    effect = {c: 0.25 * k for k, c in enumerate(CONDITION_IDS)}
    rows = []
    for p in range(participants):
        for magnitude, strong in STRONG.items():
            for c in CONDITION_IDS:
                first, second, third = rng.normal(size=3) + [effect[c], 0, 0]
                for item in range(1, 20):
                    if item in FIRST:
                        weight = strong.get(item, 0.6)
                        value = weight * first + np.sqrt(1 - weight**2) * rng.normal()
                    else:
                        value = 0.9 * (second if item in SECOND else third) \
                            + 0.44 * rng.normal()
                    rows.append([f"p{p}", 1, magnitude, c, "single", item,
                                 int(np.clip(np.round(1.3 * value), -2, 2))])
    return rows


@pytest.fixture(scope="module")
def ruled(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ruled")
    rows = ruled_rows()
    path = write_csv(folder / "exp1.csv", rows)
    return rows, folder, analyses(ratings.read([path]))


def test_experiment_1_is_analysed_per_magnitude_as_each_magnitude_alone(ruled):
    rows, folder, results = ruled
    assert [(r["magnitude"], r["pooled"]) for r in results] == [
        ("small", False), ("medium", False), ("large", False), (None, True)]
    for result in results[:3]:
        alone = write_csv(folder / f"{result['magnitude']}.csv",
                          [r for r in rows if r[2] == result["magnitude"]])
        [single] = analyses(ratings.read([alone]))
        assert single["magnitude"] == result["magnitude"] and single["n_sheets"] == 90
        assert single["eigenvalues"] == result["eigenvalues"]
        assert single["loadings"] == result["loadings"]
        assert single["means"] == result["means"]
        assert single["comparisons"] == result["comparisons"]
        assert single["kmo"] == result["kmo"] and single["bartlett"] == result["bartlett"]
    assert results[3]["n_sheets"] == 270


def test_key_pairs_follow_the_papers_rule(ruled):
    _, _, results = ruled
    strong = {r["magnitude"]: set(r["first_factor_strong"]) for r in results[:3]}
    assert {11, 12, 17} <= strong["medium"] and {12, 13, 17} <= strong["large"]
    assert 3 in strong["small"] and 3 not in strong["medium"] | strong["large"]
    for result in results:
        assert set(result["key_items"]) == {12, 17} and not result["key_rule"]["fallback"]
        assert result["key_rule"]["analyses"] == ["exp1_medium", "exp1_large"]


def test_table_4_averages_its_targets_three_conditions(ruled):
    _, _, results = ruled
    medium = results[1]
    for target, ids in TARGETS.items():
        assert len(ids) == (1 if target == "D" else 3)
        for item in range(1, 20):
            expected = np.mean([medium["means"][c][item] for c in ids])
            assert medium["target_means"][target][item] == pytest.approx(expected, abs=1e-12)
    [a, b] = paper_tables.table4(medium, "en")
    item = medium["key_items"][0]
    assert a.rows[-1][1:] == [paper_tables.number(medium["target_means"][t][item])
                              for t in "ABCD"]
    assert [row[0] for row in a.rows] == ["1/f⁰", "1/f", "1/f²", "mean"]
    assert a.rows[0][4] == paper_tables.number(medium["means"]["x"][item])  # (x) in row 1
    assert a.rows[1][4] == a.rows[2][4] == ""
    assert a.rows[1][1] == paper_tables.number(medium["means"]["ii"][item])  # (ii): A, 1/f
    assert a.rows[2][3] == paper_tables.number(medium["means"]["ix"][item])  # (ix): C, 1/f²


def exp2_rows(participants=33, seed=3):
    rng = np.random.default_rng(seed)
    effect = {"i": 0.6, "ii": -0.5, "iii": -0.3, "x": 0.7}
    rows = []
    for p in range(participants):
        for c, shift in effect.items():
            first, second = rng.normal(size=2) + [shift, 0]
            for item in range(1, 20):
                sign = -1 if item == 5 else 1  # 'not odd' on the + side loads the other way
                if item in FIRST:
                    weight = 0.97 if item in (5, 12, 17) else 0.6
                    value = sign * (weight * first + np.sqrt(1 - weight**2) * rng.normal())
                else:  # a second factor, weaker than the first
                    value = 0.7 * second + 0.71 * rng.normal()
                rows.append([f"q{p}", 2, "medium", c, "single", item,
                             int(np.clip(np.round(value), -2, 2))])
    return rows


def test_table_6_is_the_comparisons_in_the_papers_form(tmp_path):
    [result] = analyses(ratings.read([write_csv(tmp_path / "e2.csv", exp2_rows())]))
    assert set(result["key_items"]) == {5, 12, 17}
    tables = paper_tables.table6(result, "ja")
    assert len(tables) == 3
    for table, item in zip(tables, result["key_items"]):
        order = [row[0] for row in table.rows]
        ids = [text.split(")")[0][1:] for text in order]
        sign = np.sign(result["loadings"][item][0])
        assert [sign * result["means"][c][item] for c in ids] == sorted(
            sign * result["means"][c][item] for c in ids)  # along the first factor
        # the full |difference| matrix, mirrored from the printed upper triangle
        k = len(ids)
        shown = np.full((k, k), np.nan)
        starred = set()
        for i, row in enumerate(table.rows):
            for j, cell in enumerate(row[2:], start=1):
                if cell:
                    shown[i, j] = shown[j, i] = float(cell.rstrip("*"))
                    if cell.endswith("*"):
                        starred.add(frozenset((ids[i], ids[j])))
        for i in range(k):
            shown[i, i] = 0.0
        assert np.allclose(shown, shown.T)
        expected = np.abs(np.subtract.outer(*[[result["means"][c][item] for c in ids]] * 2))
        assert np.allclose(shown, expected, atol=0.005 * expected.max())  # 3 figures
        wsd = {frozenset((c["a"], c["b"])) for c in result["comparisons"]
               if c["item"] == item and c["significant"]}
        assert starred == wsd
    assert paper_tables.condition_text("x", "ja") == "(x) 一定"
    assert paper_tables.condition_text("ii", "en") == "(ii) 1/f"


def test_the_numbers_print_as_the_paper_prints_them():
    assert [paper_tables.number(v) for v in (0.875, 0.014, 0.0263, -0.791, 0.00384, 0.0,
                                             1.56, 0.333333, -0.0740)] == [
        "0.875", "0.0140", "0.0263", "-0.791", "0.00384", "0.00", "1.56", "0.333", "-0.0740"]


def test_kmo_and_bartlett_by_their_formulas():
    rng = np.random.default_rng(2)
    data = rng.normal(size=(200, 5)) + rng.normal(size=(200, 1))  # one common factor
    r = np.corrcoef(data, rowvar=False)
    overall, items = diagnostics.kmo(r)
    # two items only: the partial correlation is the correlation itself, so KMO is 0.5
    assert diagnostics.kmo(np.array([[1.0, 0.6], [0.6, 1.0]]))[0] == pytest.approx(0.5)
    assert 0.5 < overall < 1 and np.all((items > 0) & (items < 1))
    identity = diagnostics.bartlett(np.eye(5), 200)
    assert identity["chi2"] == pytest.approx(0.0, abs=1e-9) and identity["p"] == pytest.approx(1)
    assert identity["df"] == 10 and diagnostics.bartlett(r, 200)["p"] < 1e-10


def test_parallel_analysis_is_seeded_and_finds_the_planted_factors():
    rng = np.random.default_rng(4)
    latent = rng.normal(size=(150, 2))
    data = np.hstack([latent[:, [0]] + 0.6 * rng.normal(size=(150, 5)),
                      latent[:, [1]] + 0.6 * rng.normal(size=(150, 5))])
    observed = np.sort(np.linalg.eigvalsh(np.corrcoef(data, rowvar=False)))[::-1]
    first = diagnostics.parallel_analysis(150, 10, observed, iterations=100)
    again = diagnostics.parallel_analysis(150, 10, observed, iterations=100)
    assert first == again and first["n_factors"] == 2
    assert all(a <= b for a, b in zip(first["random_mean"], first["random_95"]))


def test_the_repeated_measures_anova_matches_the_textbook_sums_of_squares():
    rng = np.random.default_rng(6)
    matrix = rng.normal(size=(12, 4)) + [0.0, 0.5, 1.0, 0.2] + rng.normal(size=(12, 1))
    n, k = matrix.shape
    grand = matrix.mean()
    conditions = n * np.sum((matrix.mean(axis=0) - grand) ** 2)
    residual = np.sum((matrix - matrix.mean(axis=1, keepdims=True)
                       - matrix.mean(axis=0) + grand) ** 2)
    f = (conditions / (k - 1)) / (residual / ((n - 1) * (k - 1)))
    result = diagnostics.rm_anova(matrix, ["i", "ii", "iii", "x"])
    assert result["F"] == pytest.approx(f, rel=1e-9)
    assert (result["df1"], result["df2"]) == (3, 33)
    assert 1 / (k - 1) <= result["epsilon_gg"] <= 1 and result["p"] <= result["p_gg"]
    assert 0 < result["mauchly_w"] <= 1 and 0 <= result["mauchly_p"] <= 1
    assert diagnostics.rm_anova(np.ones((5, 4)), ["i", "ii", "iii", "x"]) is None
    few = diagnostics.rm_anova(rng.normal(size=(3, 4)), ["i", "ii", "iii", "x"])
    assert few["F"] is not None and few["mauchly_w"] is None  # 3 people, 4 conditions


def test_a_names_file_names_the_factors_and_a_wrong_one_is_refused(tmp_path):
    from helpers import run_clapview

    data = write_csv(tmp_path / "e2.csv", exp2_rows())
    names = tmp_path / "names.toml"
    names.write_text('exp2 = ["自然さ"]\n', encoding="utf-8")
    out = tmp_path / "report"
    done = run_clapview("analyze", str(data), "--out", str(out), "--names", str(names))
    assert done.returncode == 0, done.stderr
    header = (out / "table5.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header.startswith("形容詞対 (+ 側),第一因子 自然さ,第二因子")
    english = run_clapview("analyze", str(data), "--out", str(tmp_path / "en"), "--lang", "en")
    assert english.returncode == 0, english.stderr
    assert (tmp_path / "en" / "table5.csv").read_text().splitlines()[0].startswith(
        "adjective pair (+ side),F1,F2")
    for text, words in (('exp1_medium = ["x"]\n', "no analysis named exp1_medium"),
                        ('exp2 = "x"\n', "exp2 must be an array of names")):
        wrong = tmp_path / "wrong.toml"
        wrong.write_text(text)
        refused = run_clapview("analyze", str(data), "--out", str(tmp_path / "w"), "--names",
                               str(wrong))
        assert refused.returncode == 2 and words in refused.stderr, refused.stderr
        assert refused.stderr.count("\n") == 1 and not (tmp_path / "w").exists()
