import shutil

import numpy as np
import pytest

from clapview import stimuli
from clapview.errors import ClapviewError
from clapview.model import noise


def test_generate_reproduces_the_shipped_files_bit_for_bit(tmp_path):
    stimuli.generate(tmp_path)
    for path in stimuli.shipped_dir().iterdir():
        if path.suffix in (".txt", ".json"):
            assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name


def test_shipped_series_pass_the_check():
    results = stimuli.check()
    assert [r["beta"] for r in results] == [0.0, 1.0, 2.0]
    for r in results:
        assert r["ok"], r["problems"]
        assert abs(r["beta_fit_exact"] - r["beta"]) <= 0.05
        assert r["n"] == 535 and r["taps"] == 535
        assert {"beta", "seed", "n", "taps", "beta_fit_literal", "beta_fit_exact",
                "sha256", "ok"} <= set(r)


def test_shipped_seed_is_the_first_passing_from_the_base_seed():
    manifest, entries = stimuli.read_manifest(stimuli.shipped_dir())
    for beta, entry in entries.items():
        assert entry["seed"] == noise.first_passing_seed(beta, manifest["base_seed"])
        assert np.array_equal(stimuli.load_series(beta), noise.noise_series(beta, entry["seed"]))


def test_files_are_human_readable():
    text = (stimuli.shipped_dir() / "beta1.txt").read_text()
    assert text.startswith("# clapview")
    assert float(text.splitlines()[5]) == stimuli.load_series(1.0)[0]


def copy_shipped(tmp_path):
    target = tmp_path / "stimuli"
    shutil.copytree(stimuli.shipped_dir(), target, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    return target


def test_an_edited_file_fails_its_checksum(tmp_path):
    folder = copy_shipped(tmp_path)
    path = folder / "beta1.txt"
    lines = path.read_text().splitlines()
    lines[10] = repr(float(lines[10]) + 1e-9)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ClapviewError, match="checksum"):
        stimuli.load_series(1.0, folder)
    result = {r["beta"]: r for r in stimuli.check(folder)}
    assert not result[1.0]["ok"] and result[0.0]["ok"]


def test_a_corrupt_manifest_is_one_clear_error(tmp_path):
    folder = copy_shipped(tmp_path)
    (folder / "manifest.json").write_text("{not json")
    with pytest.raises(ClapviewError, match="not a clapview stimulus manifest"):
        stimuli.load_series(1.0, folder)


def test_generate_never_overwrites_different_data(tmp_path):
    folder = copy_shipped(tmp_path)
    (folder / "beta2.txt").write_text("my own data\n")
    with pytest.raises(ClapviewError, match="exists with other contents"):
        stimuli.generate(folder)
    assert (folder / "beta2.txt").read_text() == "my own data\n"
    stimuli.generate(folder, force=True)
    assert stimuli.check(folder)[2]["ok"]


def test_custom_beta_is_generated_by_the_same_rule():
    series = stimuli.series_for(0.5)
    assert abs(noise.fit_beta_exact(series) - 0.5) <= 0.05
    assert np.array_equal(series, stimuli.series_for(0.5))


def test_schedule_for_overrides_and_refusals():
    s = stimuli.schedule_for("ii", "large")
    assert np.allclose(s.amplitudes, 0.5 * (1 + 0.15 * stimuli.load_series(1.0)))
    s = stimuli.schedule_for("ii", c_f=3.0, beta=2.0)
    assert np.allclose(s.amplitudes, 0.5 * (1 + 0.03 * stimuli.load_series(2.0)))
    with pytest.raises(ClapviewError, match="--beta"):
        stimuli.schedule_for("x", beta=1.0)
    with pytest.raises(ClapviewError, match="c_f"):
        stimuli.schedule_for("ii", c_f=-1.0)
