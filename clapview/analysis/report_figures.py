"""The report's figures: scree plot with Horn's parallel analysis, the loadings as a heat
map, the condition means with 95% intervals; labels in the report's language (the IPA
Gothic font carries the Japanese)."""

import numpy as np

from clapview.experiment.sheet import ITEM_NUMBERS, labels

FONTS = ["DejaVu Sans", "IPAGothic", "IPAPGothic"]  # per glyph, the first that has it
TEXT = {
    "ja": {"factor": "因子", "eigenvalue": "固有値", "rule": "固有値 1",
           "random": "並行分析 (乱数の平均)", "scree": "スクリープロット", "loading": "因子負荷量",
           "loadings": "バリマックス回転後の因子負荷量",
           "means": "条件ごとの被験者間平均値と 95% 信頼区間 (+2 = 左の形容詞)"},
    "en": {"factor": "factor", "eigenvalue": "eigenvalue", "rule": "eigenvalue 1",
           "random": "parallel analysis (random mean)", "scree": "scree plot",
           "loading": "loading", "loadings": "varimax loadings",
           "means": "condition means with 95% CIs (+2 = left adjective)"},
}


def _png(figure):
    from clapview.figures import figure_png

    return figure_png(figure, dpi=110)


def figures(result, title, lang="ja"):
    """{file stem suffix: PNG bytes} of one analysis's figures, titled `title`."""
    import clapview.figures  # noqa: F401 (matplotlib's headless backend, before pyplot)
    import matplotlib.pyplot as plt

    words = TEXT[lang]
    out = {}
    with plt.rc_context({"font.family": FONTS}):
        fig, ax = plt.subplots(figsize=(6, 3.5))
        values = result["eigenvalues"]
        steps = range(1, len(values) + 1)
        ax.plot(steps, values, "o-", label=words["eigenvalue"])
        ax.plot(steps, result["parallel"]["random_mean"], "s--", color="0.5", ms=3,
                label=words["random"])
        ax.axhline(1.0, color="C3", lw=0.8, label=words["rule"])
        ax.set_xticks(list(steps))
        ax.set_xlabel(words["factor"])
        ax.set_ylabel(words["eigenvalue"])
        ax.set_title(f"{title}: {words['scree']}")
        ax.legend()
        fig.tight_layout()
        out["scree"] = _png(fig)

        from clapview.analysis.paper_tables import factor_groups

        rows = [(item, result["loadings"][item])
                for items in factor_groups(result).values() for item in items]
        matrix = np.array([values for _, values in rows])
        fig, ax = plt.subplots(figsize=(3.3 + 1.2 * matrix.shape[1], 0.35 * len(rows) + 1.5))
        image = ax.imshow(matrix, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
        ax.set_yticks(range(len(rows)), [f"{item}: {' / '.join(labels(int(item), lang))}"
                                         for item, _ in rows], fontsize=8)
        ax.set_xticks(range(matrix.shape[1]), [f"F{i + 1}" for i in range(matrix.shape[1])])
        fig.colorbar(image, ax=ax, label=words["loading"])
        ax.set_title(f"{title}: {words['loadings']}")
        fig.tight_layout()
        out["loadings"] = _png(fig)

        if not result["pooled"]:
            out["means"] = _means_figure(result, title, lang)
    return out


def _means_figure(result, title, lang):
    import matplotlib.pyplot as plt
    from scipy import stats

    (magnitude, table), = result["means_by_magnitude"].items()
    conditions = list(table)
    fig, axes = plt.subplots(4, 5, figsize=(15, 10), sharey=True)
    for ax, item in zip(axes.flat, ITEM_NUMBERS):
        _, matrix = result["_matrices"][(magnitude, item)]  # as the analysis built it
        means = matrix.mean(axis=0)
        half = (stats.t.ppf(0.975, len(matrix) - 1) * matrix.std(axis=0, ddof=1)
                / np.sqrt(len(matrix))) if len(matrix) > 1 else np.zeros_like(means)
        ax.errorbar(range(len(conditions)), means, yerr=half, fmt="o", capsize=2)
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_xticks(range(len(conditions)), conditions, fontsize=7)
        ax.set_title(f"{item}: {' / '.join(labels(item, lang))}", fontsize=8)
        ax.set_ylim(-2.2, 2.2)
    axes.flat[-1].axis("off")
    fig.suptitle(f"{title}: {TEXT[lang]['means']}")
    # a fixed layout: tight_layout took a third of this figure's time, for the same grid
    fig.subplots_adjust(left=0.04, right=0.99, bottom=0.04, top=0.92, wspace=0.08, hspace=0.4)
    return _png(fig)
