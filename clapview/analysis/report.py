"""The analysis report: the paper's tables 2-6 for any data set, as CSV, Markdown and a
self-contained HTML page with figures (scree plot, loadings heat map, condition means)."""

import base64
import csv
import html
import sys

import numpy as np

from clapview.analysis import ratings
from clapview.analysis.statistics import factor_analysis, tukey_comparisons
from clapview.errors import ClapviewError
from clapview.experiment.sheet import ITEM_NUMBERS, labels
from clapview.files import check_output_file, check_output_folder, remove_folder, \
    staging_folder, write_failure
from clapview.model.conditions import MAGNITUDES

STRONG_LOADING = 0.8  # marked in the loadings tables, as the paper's tables 2 and 5
HEYWOOD_COMMUNALITY = 1.0  # at or above it a solution is improper (a Heywood case)


def analyse_experiment(sheets, n_factors=None, method="wsd", alpha=0.01, warn=None):
    """Factor analysis, means, ranges and comparisons of one experiment's final sheets."""
    variances = sheets.scores.var(axis=0)
    kept = [i for i, v in zip(ITEM_NUMBERS, variances) if v > 0]
    for item, variance in zip(ITEM_NUMBERS, variances):
        if variance == 0 and warn:
            warn(f"experiment {sheets.experiment}: item {item} has zero variance and is left "
                 "out of the factor analysis")
    solution = factor_analysis(sheets.scores[:, [i - 1 for i in kept]], kept, n_factors)
    heywood = heywood_items(solution)
    if heywood and warn:
        warn(heywood_text(sheets.experiment, heywood))
    magnitudes = [m for m in MAGNITUDES if m in set(sheets.magnitudes)]
    means_by_magnitude, ranges, comparisons = {}, {}, []
    for magnitude in magnitudes:
        table = {}
        for index, item in enumerate(ITEM_NUMBERS):
            people, conditions, matrix = sheets.matrix(magnitude, index)
            for c, mean in zip(conditions, matrix.mean(axis=0)):
                table.setdefault(c, {})[item] = float(mean)
            for pair in tukey_comparisons(matrix, conditions, alpha, method):
                comparisons.append({"magnitude": magnitude, "item": item, **pair})
        means_by_magnitude[magnitude] = table
        ranges[magnitude] = {item: max(t[item] for t in table.values())
                             - min(t[item] for t in table.values()) for item in ITEM_NUMBERS}
    conditions = list(means_by_magnitude[magnitudes[0]])
    means = {c: {item: float(np.mean([means_by_magnitude[m][c][item] for m in magnitudes]))
                 for item in ITEM_NUMBERS} for c in conditions}
    return {
        "experiment": sheets.experiment,
        "sheets": len(sheets.scores),
        "participants": len(set(sheets.participants)),
        "eigenvalues": [float(v) for v in solution.eigenvalues],
        "n_factors": solution.loadings.shape[1],
        "items_analysed": list(solution.items),
        "loadings": {item: [float(v) for v in row]
                     for item, row in zip(solution.items, solution.loadings)},
        "communalities": {item: float(v) for item, v in zip(solution.items,
                                                            solution.communalities)},
        "heywood": heywood,
        "means": means,
        "means_by_magnitude": means_by_magnitude,
        "ranges": ranges if len(magnitudes) > 1 else {},
        "comparisons": comparisons,
        "method": method,
        "alpha": alpha,
        "_sheets": sheets,
    }


def heywood_items(solution):
    """The items of an improper solution (a Heywood case): communality >= 1, so the
    unique variance left to them is zero or negative, and a loading may pass +-1."""
    return [{"item": item, "communality": float(h),
             "largest_loading": float(row[np.argmax(np.abs(row))])}
            for item, h, row in zip(solution.items, solution.communalities, solution.loadings)
            if h >= HEYWOOD_COMMUNALITY]


def heywood_text(experiment, heywood):
    items = "; ".join(f"item {h['item']}: communality {h['communality']:.3f}, loading "
                      f"{h['largest_loading']:.3f}" for h in heywood)
    return (f"experiment {experiment}: a Heywood case ({items}): a communality of 1 or more "
            "leaves the item a negative unique variance, so this factor solution is "
            "improper, most often from too few sheets for the number of factors, or an item "
            "that nearly repeats others; fit fewer factors (--factors) or rate with more "
            "participants before reading its loadings")


def sorted_loadings(result):
    """Rows (item, factor, loadings) grouped by each item's factor of largest |loading|,
    strongest first within a factor (the layout of the paper's tables 2 and 5)."""
    rows = []
    for item, values in result["loadings"].items():
        factor = int(np.argmax(np.abs(values)))
        rows.append((factor, -abs(values[factor]), item, values))
    return [(item, factor, values) for factor, _, item, values in sorted(rows)]


def _png(figure):
    from clapview.figures import figure_png

    return figure_png(figure, dpi=110)


def figures(result):
    """{file name: PNG bytes} of the experiment's figures."""
    import clapview.figures  # noqa: F401 (matplotlib's headless backend, before pyplot)
    import matplotlib.pyplot as plt

    e = result["experiment"]
    out = {}
    fig, ax = plt.subplots(figsize=(6, 3.5))
    values = result["eigenvalues"]
    ax.plot(range(1, len(values) + 1), values, "o-")
    ax.axhline(1.0, color="C3", lw=0.8, label="eigenvalue 1")
    ax.set_xlabel("factor")
    ax.set_ylabel("eigenvalue")
    ax.set_title(f"Experiment {e}: scree plot")
    ax.legend()
    fig.tight_layout()
    out[f"exp{e}_scree.png"] = _png(fig)

    rows = sorted_loadings(result)
    matrix = np.array([values for _, _, values in rows])
    fig, ax = plt.subplots(figsize=(2 + 1.2 * matrix.shape[1], 0.35 * len(rows) + 1.5))
    image = ax.imshow(matrix, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    ax.set_yticks(range(len(rows)), [f"{item}: {' / '.join(labels(item, 'en'))}"
                                     for item, _, _ in rows], fontsize=8)
    ax.set_xticks(range(matrix.shape[1]), [f"F{i + 1}" for i in range(matrix.shape[1])])
    fig.colorbar(image, ax=ax, label="loading")
    ax.set_title(f"Experiment {e}: varimax loadings")
    fig.tight_layout()
    out[f"exp{e}_loadings.png"] = _png(fig)

    sheets = result["_sheets"]
    for magnitude, table in result["means_by_magnitude"].items():
        conditions = list(table)
        fig, axes = plt.subplots(4, 5, figsize=(15, 10), sharey=True)
        for index, (ax, item) in enumerate(zip(axes.flat, ITEM_NUMBERS)):
            _, _, matrix = sheets.matrix(magnitude, index)
            means = matrix.mean(axis=0)
            if len(matrix) > 1:
                from scipy import stats

                half = stats.t.ppf(0.975, len(matrix) - 1) * matrix.std(axis=0, ddof=1) \
                    / np.sqrt(len(matrix))
            else:
                half = np.zeros_like(means)
            ax.errorbar(range(len(conditions)), means, yerr=half, fmt="o", capsize=2)
            ax.axhline(0, color="0.7", lw=0.6)
            ax.set_xticks(range(len(conditions)), conditions, fontsize=7)
            ax.set_title(f"{item}: {' / '.join(labels(item, 'en'))}", fontsize=8)
            ax.set_ylim(-2.2, 2.2)
        axes.flat[-1].axis("off")
        fig.suptitle(f"Experiment {e}, {magnitude}: condition means with 95% CIs "
                     "(+2 = left adjective)")
        fig.tight_layout()
        out[f"exp{e}_means_{magnitude}.png"] = _png(fig)
    return out


def tables(result):
    """{file name: (header, rows)} of every table of the experiment."""
    e = result["experiment"]
    out = {}
    factors = result["n_factors"]
    out[f"exp{e}_loadings.csv"] = (
        ["item", "left", "right", "factor"] + [f"F{i + 1}" for i in range(factors)]
        + ["communality"],
        [[item, *labels(item, "en"), factor + 1, *[round(v, 4) for v in values],
          round(result["communalities"][item], 4)]
         for item, factor, values in sorted_loadings(result)])
    out[f"exp{e}_eigenvalues.csv"] = (["factor", "eigenvalue"],
                                      [[i + 1, round(v, 6)] for i, v in
                                       enumerate(result["eigenvalues"])])
    for magnitude, table in result["means_by_magnitude"].items():
        conditions = list(table)
        out[f"exp{e}_means_{magnitude}.csv"] = (
            ["item", "left", "right", *conditions],
            [[item, *labels(item, "en"), *[round(table[c][item], 4) for c in conditions]]
             for item in ITEM_NUMBERS])
    if result["ranges"]:
        magnitudes = list(result["ranges"])
        out[f"exp{e}_ranges.csv"] = (
            ["item", "left", "right", *magnitudes],
            [[item, *labels(item, "en"), *[round(result["ranges"][m][item], 4)
                                           for m in magnitudes]] for item in ITEM_NUMBERS])
    out[f"exp{e}_comparisons.csv"] = (
        ["magnitude", "item", "a", "b", "diff", "critical", "significant", "steps", "mse", "df"],
        [[c["magnitude"], c["item"], c["a"], c["b"], round(c["diff"], 4), round(c["critical"], 4),
          "*" if c["significant"] else "", c["steps"], round(c["mse"], 6), c["df"]]
         for c in result["comparisons"]])
    return out


def _markdown_table(header, rows):
    lines = ["| " + " | ".join(map(str, header)) + " |",
             "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(str, row)) + " |" for row in rows]
    return "\n".join(lines)


def _html_cell(value):
    """A table cell, with Markdown's **strong** loadings in <b>."""
    text = html.escape(str(value))
    if text.startswith("**") and text.endswith("**"):
        return f"<b>{text[2:-2]}</b>"
    return text


def _strong(values):
    return [f"**{v:.3f}**" if abs(v) >= STRONG_LOADING else f"{v:.3f}" for v in values]


def write_report(results, out_dir, inputs=()):
    """Write every table, figure, report.md and report.html into out_dir, all or nothing:
    the report is assembled in a temporary folder and moved into place at the end. No
    file of the report replaces one of `inputs`."""
    out_dir = check_output_folder(out_dir, "--out", inputs)
    staging = staging_folder(out_dir)
    try:
        markdown = ["# clapview analysis report", ""]
        body = ["<h1>clapview analysis report</h1>"]
        for result in results:
            e = result["experiment"]
            method = "Tukey's WSD" if result["method"] == "wsd" else "Tukey's HSD"
            intro = (f"Experiment {e}: {result['sheets']} final sheets from "
                     f"{result['participants']} participants. Principal-axis factoring, "
                     f"Kaiser-normalised varimax, {result['n_factors']} factors (eigenvalues "
                     f">= 1); loadings >= {STRONG_LOADING} in bold. Comparisons: {method} at "
                     f"{result['alpha']:.0%}, within-participant error; * significant.")
            markdown += [f"## Experiment {e}", "", intro, ""]
            body += [f"<h2>Experiment {e}</h2>", f"<p>{html.escape(intro)}</p>"]
            if result["heywood"]:
                caution = "Caution: " + heywood_text(e, result["heywood"]) + "."
                markdown += [f"**{caution}**", ""]
                body.append(f'<p class="caution"><b>{html.escape(caution)}</b></p>')
            for name, png in figures(result).items():
                (staging / name).write_bytes(png)
                markdown += [f"![{name}]({name})", ""]
                encoded = base64.b64encode(png).decode()
                body.append(f'<figure><img alt="{name}" title="{name}" '
                            f'src="data:image/png;base64,{encoded}"><figcaption>{name}'
                            "</figcaption></figure>")
            for name, (header, rows) in tables(result).items():
                with open(staging / name, "w", newline="") as stream:
                    writer = csv.writer(stream)
                    writer.writerow(header)
                    writer.writerows(rows)
                shown = rows
                if name.endswith("_loadings.csv"):
                    shown = [r[:4] + _strong(r[4:-1]) + r[-1:] for r in rows]
                if name.endswith("_comparisons.csv"):
                    shown = [r for r in rows if r[6] == "*"]
                    name = name.replace(".csv", " (significant pairs; all in the CSV)")
                markdown += [f"### {name}", "", _markdown_table(header, shown), ""]
                body += [f"<h3>{html.escape(name)}</h3>", "<table>",
                         "<tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
                         + "</tr>"]
                body += ["<tr>" + "".join(f"<td>{_html_cell(v)}</td>" for v in row) + "</tr>"
                         for row in shown]
                body.append("</table>")
        (staging / "report.md").write_text("\n".join(markdown) + "\n", encoding="utf-8")
        page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>clapview analysis"
                "</title><style>body{font-family:sans-serif;max-width:70em;margin:auto}"
                "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}"
                "img{max-width:100%}.caution{color:#a00000}</style></head><body>" + "\n".join(body)
                + "</body></html>\n")
        (staging / "report.html").write_text(page, encoding="utf-8")
        if out_dir.exists():
            targets = [out_dir / path.name for path in staging.iterdir()]
            for target in targets:  # all checked before the first is replaced
                check_output_file(target, "--out", inputs)
            for path in staging.iterdir():
                path.replace(out_dir / path.name)
            staging.rmdir()
        else:
            staging.rename(out_dir)
    except OSError as error:  # a full disk, say: the partial report goes with its folder
        remove_folder(staging)
        raise write_failure(error, out_dir, "report") from None
    except BaseException:
        remove_folder(staging)
        raise


def analyze(paths, out_dir, n_factors=None, method="wsd", alpha=0.01, include_simulated=False):
    """Read, analyse and report; returns SPEC section 11's list of objects."""
    if not 0 < alpha < 1:
        raise ClapviewError(f"--alpha must lie between 0 and 1, got {alpha}")
    check_output_folder(out_dir, "--out", paths)

    def warn(message):
        print(f"clapview: warning: {message}", file=sys.stderr)

    experiments = ratings.read(paths, include_simulated)
    results = [analyse_experiment(sheets, n_factors, method, alpha, warn)
               for sheets in experiments.values()]
    write_report(results, out_dir, paths)
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in results]
