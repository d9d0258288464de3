"""The report as a person sees it: report.html rendered in headless Chromium,
Japanese and English, with real glyphs (no tofu) for every Japanese character it uses, and
the figures' Japanese labels drawn with the IPA font."""

import shutil
import subprocess
import unicodedata
import warnings

import numpy as np
import pytest
from helpers import run_clapview
from PIL import Image
from test_analysis import write_csv
from test_paper_tables import exp2_rows

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--hide-scrollbars"]


def chromium():
    for name in ("chromium", "chromium-browser"):
        if shutil.which(name):
            return name
    pytest.skip("chromium is not installed (Debian: apt-get install chromium)")


def screenshot(page, out, size, profile):
    done = subprocess.run([chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                           f"--window-size={size[0]},{size[1]}", f"--screenshot={out}",
                           page.as_uri()], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and out.exists(), done.stderr
    return np.asarray(Image.open(out).convert("L"), dtype=float)


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reports")
    data = write_csv(folder / "e2.csv", exp2_rows())
    out = {}
    for lang in ("ja", "en"):
        done = run_clapview("analyze", str(data), "--out", str(folder / lang), "--lang", lang)
        assert done.returncode == 0, done.stderr
        out[lang] = folder / lang / "report.html"
    return folder, out


@pytest.mark.parametrize("lang", ["ja", "en"])
def test_the_report_renders_with_its_tables(reports, lang):
    folder, pages = reports
    image = screenshot(pages[lang], folder / f"{lang}.png", (1000, 1400), folder / "profile")
    ink = image < 128
    assert 0.01 < ink.mean() < 0.5  # text and table rules on a white page
    rows_with_ink = np.flatnonzero(ink.any(axis=1))
    assert rows_with_ink[-1] - rows_with_ink[0] > 1000  # the whole height is used
    text = pages[lang].read_text(encoding="utf-8")
    assert ("表 6 (a)" if lang == "ja" else "Table 6 (a)") in text


def test_every_japanese_character_of_the_report_has_a_glyph(reports):
    """Tofu is one box for every missing character: render each distinct Japanese
    character of the report alone, in the report's own font stack; no two may look alike,
    and each must have ink."""
    folder, pages = reports
    text = pages["ja"].read_text(encoding="utf-8")
    style = text[text.index("<style>"):text.index("</style>") + len("</style>")]
    japanese = sorted({c for c in text if unicodedata.name(c, "").startswith(
        ("CJK UNIFIED", "HIRAGANA", "KATAKANA"))})
    assert len(japanese) > 40
    sample = japanese[:: max(1, len(japanese) // 24)]  # two dozen, across the range
    cells = "".join(f'<div style="position:absolute;left:{(k % 8) * 120}px;'
                    f'top:{(k // 8) * 120}px;font-size:96px;line-height:120px">{c}</div>'
                    for k, c in enumerate(sample))
    page = folder / "glyphs.html"
    page.write_text(f"<!DOCTYPE html><html lang='ja'><head><meta charset='utf-8'>{style}"
                    f"</head><body style='margin:0'>{cells}</body></html>", encoding="utf-8")
    image = screenshot(page, folder / "glyphs.png", (960, 120 * (len(sample) // 8 + 1)),
                       folder / "profile")
    glyphs = [image[(k // 8) * 120:(k // 8 + 1) * 120, (k % 8) * 120:(k % 8 + 1) * 120] < 128
              for k in range(len(sample))]
    assert all(g.mean() > 0.02 for g in glyphs)
    for a in range(len(glyphs)):
        for b in range(a + 1, len(glyphs)):
            assert np.mean(glyphs[a] != glyphs[b]) > 0.02, (sample[a], sample[b])


def test_the_figures_draw_their_japanese_labels(tmp_path):
    from clapview.analysis import ratings
    from clapview.analysis.analyses import analyses
    from clapview.analysis.report_figures import figures

    [result] = analyses(ratings.read([write_csv(tmp_path / "e2.csv", exp2_rows())]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pngs = figures(result, "第二次評価実験", "ja")
    missing = [str(w.message) for w in caught if "missing from" in str(w.message)]
    assert not missing, missing[:3]
    assert set(pngs) == {"scree", "loadings", "means"}


def test_the_means_figure_shows_every_interval_whole(tmp_path):
    """Five participants, four of whom rate item 11 of condition x +2 and one -2: its
    interval reaches to about +3.4, past the scale's ±2 (an axis that stops at ±2.2 would
    cut it); the shared axis holds every interval whole, the scale's ends marked."""
    from clapview.analysis import ratings
    from clapview.analysis.analyses import analyses
    from clapview.analysis.report_figures import SCALE_END, means_figure

    rows = [r[:6] + [(-2 if r[0] == "q0" else 2) if (r[3], r[5]) == ("x", 11) else r[6]]
            for r in exp2_rows(participants=5)]
    [result] = analyses(ratings.read([write_csv(tmp_path / "e2.csv", rows)]))
    figure = means_figure(result, "Experiment 2", "en")
    ends = []
    for ax in figure.axes[:19]:
        low, high = ax.get_ylim()
        (segments,) = [c.get_segments() for c in ax.containers[0].lines[2]]
        for (_, bottom), (_, top) in segments:
            ends += [bottom, top]
            assert low < bottom and top < high
        assert {line.get_ydata()[0] for line in ax.get_lines()
                if line.get_linestyle() == "--"} == {-SCALE_END, SCALE_END}
    assert max(ends) > 3.3  # the interval an axis at ±2.2 would cut
    import matplotlib.pyplot as plt

    plt.close(figure)


def test_the_reports_figures_have_captions_not_file_names(reports):
    import re

    _, pages = reports
    for lang, words in (("en", "95% confidence interval"), ("ja", "95% 信頼区間")):
        text = pages[lang].read_text(encoding="utf-8")
        captions = re.findall(r"<figcaption>(.*?)</figcaption>", text)
        assert len(captions) == 3 and not any(".png" in c for c in captions), captions
        assert words in captions[2] and 'alt="exp2' not in text
