import json
import shutil

import numpy as np
import pytest

from clapview.errors import ClapviewError
from clapview.model import noise
from clapview.stimulus import series_files


def test_generate_reproduces_the_shipped_files_bit_for_bit(tmp_path):
    """The series are bit for bit; the manifest's spectral fits are least-squares results
    whose last digit depends on the CPU's SIMD path (numpy on AVX-512 and on AVX2 differ
    in the 16th digit), so they are compared to 1e-12 and everything else exactly."""
    series_files.generate(tmp_path)
    for path in series_files.shipped_dir().glob("*.txt"):
        assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name
    made = json.loads((tmp_path / "manifest.json").read_text())
    shipped = json.loads((series_files.shipped_dir() / "manifest.json").read_text())
    fits = ("beta_fit_literal", "beta_fit_exact")
    for entry, expected in zip(made.pop("series"), shipped.pop("series"), strict=True):
        for key in fits:
            assert entry.pop(key) == pytest.approx(expected.pop(key), rel=0, abs=1e-12), key
        assert entry == expected
    assert made == shipped


def test_shipped_series_pass_the_check():
    results = series_files.check()
    assert [r["beta"] for r in results] == [0.0, 1.0, 2.0]
    for r in results:
        assert r["ok"], r["problems"]
        assert abs(r["beta_fit_exact"] - r["beta"]) <= 0.05
        assert r["n"] == 535 and r["taps"] == 535
        assert {"beta", "seed", "n", "taps", "beta_fit_literal", "beta_fit_exact",
                "sha256", "ok"} <= set(r)


def test_shipped_seed_is_the_first_passing_from_the_base_seed():
    manifest, entries = series_files.read_manifest(series_files.shipped_dir())
    for beta, entry in entries.items():
        assert entry["seed"] == noise.first_passing_seed(beta, manifest["base_seed"])
        assert np.array_equal(series_files.load_series(beta),
                              noise.noise_series(beta, entry["seed"]))


def test_files_are_human_readable():
    text = (series_files.shipped_dir() / "beta1.txt").read_text()
    assert text.startswith("# clapview")
    assert float(text.splitlines()[5]) == series_files.load_series(1.0)[0]


def copy_shipped(tmp_path):
    target = tmp_path / "stimuli"
    shutil.copytree(series_files.shipped_dir(), target,
                    ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    return target


def test_an_edited_file_fails_its_checksum(tmp_path):
    folder = copy_shipped(tmp_path)
    path = folder / "beta1.txt"
    lines = path.read_text().splitlines()
    lines[10] = repr(float(lines[10]) + 1e-9)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ClapviewError, match="checksum"):
        series_files.load_series(1.0, folder)
    result = {r["beta"]: r for r in series_files.check(folder)}
    assert not result[1.0]["ok"] and result[0.0]["ok"]


def test_a_corrupt_manifest_is_one_clear_error(tmp_path):
    folder = copy_shipped(tmp_path)
    (folder / "manifest.json").write_text("{not json")
    with pytest.raises(ClapviewError, match="not a clapview stimulus manifest"):
        series_files.load_series(1.0, folder)


def test_generate_never_overwrites_different_data(tmp_path):
    folder = copy_shipped(tmp_path)
    (folder / "beta2.txt").write_text("my own data\n")
    with pytest.raises(ClapviewError, match="exists with other contents"):
        series_files.generate(folder)
    assert (folder / "beta2.txt").read_text() == "my own data\n"
    series_files.generate(folder, force=True)
    assert series_files.check(folder)[2]["ok"]


def test_custom_beta_is_generated_by_the_same_rule():
    series = series_files.series_for(0.5)
    assert abs(noise.fit_beta_exact(series) - 0.5) <= 0.05
    assert np.array_equal(series, series_files.series_for(0.5))

