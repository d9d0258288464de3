"""Tables 2-6 of the paper, in its form: captions, rows and number format as printed, in
Japanese (the paper's) or English; and the supplements a reader checks them by."""

from dataclasses import dataclass, field

import numpy as np

from clapview.analysis.analyses import KEY_LOADING, TARGETS, label
from clapview.experiment.sheet import ITEM_NUMBERS, labels
from clapview.model.conditions import CONDITIONS, MAGNITUDES

WORDS = {
    "ja": {
        "small": "ゆらぎ小", "medium": "ゆらぎ中", "large": "ゆらぎ大",
        "pair": "形容詞対 (+ 側)", "factor": "第{}因子", "mean": "平均値",
        "between": "被験者間平均値", "difference": "被験者間平均値の差の絶対値",
        "constant": "一定", "numerals": "一二三四五六七八九十",
        "table2": "表 2 ({letter}): 第一次評価実験結果における因子と因子負荷量 ({magnitude})",
        "table3": "表 3: 第一次評価実験での、ゆらぎの各大きさにおける (i) から (x) までの各被験者間"
                  "平均値の、最高と最低との差",
        "table3_all": "表 3 (補足): 全形容詞対",
        "table4": "表 4 ({letter}): 第一次評価実験における“ゆらぎ中”での被験者間平均値: 「{pair}」",
        "table5": "表 5: 第二次評価実験における因子と因子負荷量",
        "table6": "表 6 ({letter}): 第二次評価実験における、被験者間平均値、条件による被験者間平均値の"
                  "差の絶対値、検定結果 (*印が付されたものが有意差あり): 「{pair}」",
        "pooled": "補足: 第一次評価実験の全大きさをまとめた因子分析",
        "shown": "因子負荷量の絶対値が {limit} 以上の形容詞対はすべて、それがない因子は最大のものだけを"
                 "示す (全項目は CSV)。",
    },
    "en": {
        "small": "small", "medium": "medium", "large": "large",
        "pair": "adjective pair (+ side)", "factor": "F{}", "mean": "mean",
        "between": "mean", "difference": "|difference of means|",
        "constant": "constant", "numerals": None,
        "table2": "Table 2 ({letter}): experiment 1, factors and loadings ({magnitude})",
        "table3": "Table 3: experiment 1, highest minus lowest of the means of (i)-(x), per "
                  "magnitude",
        "table3_all": "Table 3 (supplement): every adjective pair",
        "table4": "Table 4 ({letter}): experiment 1, medium magnitude, means: \"{pair}\"",
        "table5": "Table 5: experiment 2, factors and loadings",
        "table6": "Table 6 ({letter}): experiment 2, means, |differences| between conditions "
                  "and the test (* significant): \"{pair}\"",
        "pooled": "Supplement: experiment 1's factor analysis over all magnitudes pooled",
        "shown": "Every pair with |loading| >= {limit} is shown; a factor with none shows its "
                 "largest only (every item in the CSV).",
    },
}
BETA_TEXT = {0.0: "1/f⁰", 1.0: "1/f", 2.0: "1/f²"}
CONDITION = {c.id: c for c in CONDITIONS}


@dataclass
class Table:
    """One printed table: a caption, a header and rows of text, notes under it; `name`
    is its CSV file's stem."""

    name: str
    caption: str
    header: list
    rows: list
    notes: list = field(default_factory=list)


def number(value):
    """Three significant figures, trailing zeros kept, as the paper prints (0.0140, 1.56)."""
    return format(value, "#.3g").rstrip(".") if value != 0 else "0.00"


def pair_text(item, lang):
    left, right = labels(item, lang)
    return f"{left}-{right}"


def plus_side(item, lang):
    return labels(item, lang)[0]


def condition_text(token, lang):
    """(ii) 1/f; (v) B 1/f; (x) constant; (ii) 1/f, phase: a condition as table 6 names
    it (one of its own control surrogate with the control's name)."""
    from clapview.model.conditions import split_token

    c, control = split_token(token)
    if c.beta is None:
        return f"({c.id}) {WORDS[lang]['constant']}"
    target = "" if c.target == "A" else f"{c.target} "
    return f"({c.id}) {target}{BETA_TEXT[c.beta]}" + (f", {control}" if control else "")


def factor_header(k, lang, names):
    words = WORDS[lang]
    if words["numerals"]:
        head = words["factor"].format(words["numerals"][k] if k < 10 else k + 1)
    else:
        head = words["factor"].format(k + 1)
    return f"{head} {names[k]}" if k < len(names) and names[k] else head


def factor_groups(result):
    """Items by the factor of their largest |loading|, strongest first (tables 2, 5)."""
    groups = {k: [] for k in range(result["n_factors"])}
    for item, values in result["loadings"].items():
        k = int(np.argmax(np.abs(values)))
        groups[k].append((-abs(values[k]), int(item)))
    return {k: [item for _, item in sorted(rows)] for k, rows in groups.items()}


def loadings_table(result, name, caption, lang, names, every_item=False):
    """Tables 2 and 5: per factor its items by |loading|; those >= 0.8 all shown, a factor
    with none by its largest alone (every_item: all, for the supplement)."""
    rows = []
    for k, items in factor_groups(result).items():
        strong = [i for i in items if abs(result["loadings"][i][k]) >= KEY_LOADING]
        shown = items if every_item else (strong or items[:1])
        for item in shown:
            rows.append([plus_side(item, lang)]
                        + [number(v) for v in result["loadings"][item]])
        if not every_item and len(shown) < len(items):
            rows.append(["⋮"] * (1 + result["n_factors"]))
    header = [WORDS[lang]["pair"]] + [factor_header(k, lang, names)
                                      for k in range(result["n_factors"])]
    notes = [] if every_item else [WORDS[lang]["shown"].format(limit=KEY_LOADING)]
    return Table(name, caption, header, rows, notes)


def table2(result, lang, names=()):
    letter = "abc"[list(MAGNITUDES).index(result["magnitude"])]
    caption = WORDS[lang]["table2"].format(letter=letter,
                                           magnitude=WORDS[lang][result["magnitude"]])
    return loadings_table(result, f"table2{letter}", caption, lang, names)


def table5(result, lang, names=()):
    return loadings_table(result, "table5", WORDS[lang]["table5"], lang, names)


def table3(per_magnitude, lang, every_item=False):
    """Highest minus lowest condition mean per magnitude: the key pairs (or every item)."""
    items = ITEM_NUMBERS if every_item else per_magnitude[0]["key_items"]
    header = [WORDS[lang]["pair"]] + [WORDS[lang][r["magnitude"]] for r in per_magnitude]
    rows = [[plus_side(item, lang)] + [number(r["ranges"][r["magnitude"]][item])
                                       for r in per_magnitude] for item in items]
    name, caption = ("table3_all", WORDS[lang]["table3_all"]) if every_item else \
        ("table3", WORDS[lang]["table3"])
    return Table(name, caption, header, rows)


def table4(medium, lang):
    """Per key pair at the medium magnitude: rows beta, columns target (A)-(D), with each
    target's average of its conditions' means."""
    tables = []
    for letter, item in zip("abcdefghijklmnopqrstuvwxyz", medium["key_items"]):
        rows = []
        for beta in (0.0, 1.0, 2.0):
            row = [BETA_TEXT[beta]]
            for target, ids in TARGETS.items():
                cell = [c for c in ids if CONDITION[c].beta == beta]
                if target == "D" and beta == 0.0:
                    cell = list(ids)  # (x) sits in the first row, as in the paper
                row.append(number(medium["means"][cell[0]][item]) if cell else "")
            rows.append(row)
        rows.append([WORDS[lang]["mean"]] + [number(medium["target_means"][t][item])
                                             for t in TARGETS])
        caption = WORDS[lang]["table4"].format(letter=letter, pair=pair_text(item, lang))
        tables.append(Table(f"table4{letter}", caption, [""] + [f"({t})" for t in TARGETS],
                            rows))
    return tables


def ordered_conditions(result, item):
    """The conditions in the order of table 6: along the first factor, the mean times
    the sign of the item's first-factor loading, lowest first (so for 'unnatural-natural'
    the most natural leads, and for 'not odd-odd', whose + side loads the other way, too)."""
    sign = np.sign(result["loadings"][item][0]) or 1.0
    means = {c: result["means"][c][item] for c in result["means"]}
    return sorted(means, key=lambda c: (sign * means[c], c))


def table6(result, lang):
    """Per key pair: the conditions' means in order, the |difference| matrix above the
    diagonal, * where the comparison is significant."""
    tables = []
    for letter, item in zip("abcdefghijklmnopqrstuvwxyz", result["key_items"]):
        order = ordered_conditions(result, item)
        significant = {frozenset((c["a"], c["b"])): c["significant"]
                       for c in result["comparisons"] if c["item"] == item}
        means = result["means"]
        rows = []
        for i, a in enumerate(order):
            row = [condition_text(a, lang), number(means[a][item])]
            for j, b in enumerate(order[1:], start=1):
                if j <= i:
                    row.append("")
                    continue
                star = "*" if significant[frozenset((a, b))] else ""
                row.append(number(abs(means[a][item] - means[b][item])) + star)
            rows.append(row)
        header = ["", WORDS[lang]["between"]] + [condition_text(c, lang) for c in order[1:]]
        caption = WORDS[lang]["table6"].format(letter=letter, pair=pair_text(item, lang))
        method = "Tukey WSD" if result["method"] == "wsd" else "Tukey HSD"
        notes = [f"{WORDS[lang]['difference']}; {method}, α = {result['alpha']:g}"]
        tables.append(Table(f"table6{letter}", caption, header, rows, notes))
    return tables


def paper_tables(results, lang="ja", names=None):
    """Tables 2-6 (and their supplements) from `analyses`' results, in the paper's order."""
    names = names or {}
    out = []
    exp1 = [r for r in results if r["experiment"] == 1 and not r["pooled"]
            and r["magnitude"]]
    exp2 = [r for r in results if r["experiment"] == 2]
    out += [table2(r, lang, names.get(label(r), ())) for r in exp1]
    if exp1:
        out += [table3(exp1, lang), table3(exp1, lang, every_item=True)]
    medium = [r for r in exp1 if r["magnitude"] == "medium" and r["target_means"]]
    if medium and len(medium[0]["target_means"]) == len(TARGETS):
        out += table4(medium[0], lang)
    for r in exp2:
        out += [table5(r, lang, names.get(label(r), ())), *table6(r, lang)]
    return out
