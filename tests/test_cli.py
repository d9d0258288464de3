"""The command line as a user meets it: real processes, exit codes, one-line errors."""

import csv
import io
import json

import numpy as np
import pytest
from helpers import run_clapview as clapview

from clapview.model.motion import TRAJECTORY_COLUMNS


def test_conditions_json():
    result = clapview("conditions", "--json")
    assert result.returncode == 0
    table = json.loads(result.stdout)
    assert [c["id"] for c in table["conditions"]][-1] == "x"
    assert table["magnitudes"]["medium"] == 10.6


def test_trajectory_csv_has_the_contract_columns_and_every_frame():
    result = clapview("trajectory", "--condition", "ix", "--magnitude", "large")
    assert result.returncode == 0, result.stderr
    rows = list(csv.reader(io.StringIO(result.stdout)))
    assert rows[0] == TRAJECTORY_COLUMNS
    assert len(rows) - 1 == 11235
    values = np.array(rows[1:], dtype=float)
    assert values[-1, 0] == 11234 and values[-1, 1] == pytest.approx(11234 / 75)
    assert np.all(values[:, 8] >= 0.0125) and np.allclose(values[:, 8], -values[:, 11])
    assert values[:, 2].max() == 534


def test_trajectory_frames_fps_and_json():
    result = clapview("trajectory", "--frames", "10:15", "--fps", "60", "--format", "json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [r["frame"] for r in rows] == [10, 11, 12, 13, 14]
    assert rows[0]["time"] == pytest.approx(10 / 60)
    assert set(rows[0]) == set(TRAJECTORY_COLUMNS)


def test_stimuli_check_json():
    result = clapview("stimuli", "check", "--json")
    assert result.returncode == 0, result.stderr
    assert all(r["ok"] for r in json.loads(result.stdout))


def test_plots_write_pngs(tmp_path):
    for kind in ("waveform", "series", "spectrum"):
        out = tmp_path / f"{kind}.png"
        result = clapview("plot", kind, "--out", str(out))
        assert result.returncode == 0, result.stderr
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, words", [
    (["trajectory", "--condition", "xi"], "unknown condition"),
    (["trajectory", "--magnitude", "huge"], "unknown magnitude"),
    (["trajectory", "--beta", "-1"], "beta"),
    (["trajectory", "--cf", "900"], "non-positive"),
    (["trajectory", "--frames", "9:3"], "--frames"),
    (["trajectory", "--fps", "0"], "--fps"),
    (["trajectory", "--out", "/nonexistent/dir/t.csv"], "cannot write"),
    (["plot", "waveform", "--out", "/nonexistent/dir/w.png"], "cannot write"),
    (["plot", "cats", "--out", "x.png"], "invalid choice"),
    (["nonsense"], "invalid choice"),
])
def test_bad_input_is_one_line_exit_2(args, words):
    result = clapview(*args)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_unwritable_out_leaves_the_existing_file_alone(tmp_path):
    out = tmp_path / "keep.csv"
    out.write_text("precious\n")
    result = clapview("trajectory", "--cf", "900", "--out", str(out))
    assert result.returncode == 2
    assert out.read_text() == "precious\n"


def test_stimuli_generate_refuses_to_overwrite_other_data(tmp_path):
    folder = tmp_path / "s"
    folder.mkdir()
    (folder / "beta0.txt").write_text("mine\n")
    result = clapview("stimuli", "generate", "--dir", str(folder))
    assert result.returncode == 2 and "--force" in result.stderr
    assert (folder / "beta0.txt").read_text() == "mine\n"
    assert clapview("stimuli", "generate", "--dir", str(folder), "--force").returncode == 0
    assert clapview("stimuli", "check", "--dir", str(folder)).returncode == 0


def test_a_corrupted_stimulus_file_fails_check_with_exit_2(tmp_path):
    folder = tmp_path / "s"
    assert clapview("stimuli", "generate", "--dir", str(folder)).returncode == 0
    with open(folder / "beta2.txt", "a") as stream:
        stream.write("0.5\n")
    result = clapview("stimuli", "check", "--dir", str(folder))
    assert result.returncode == 2 and "checksum" in result.stderr


def test_version_is_the_installed_packages():
    from clapview import __version__

    result = clapview("--version")
    assert result.returncode == 0 and result.stdout == f"clapview {__version__}\n"
    assert __version__ != "unknown"


def test_a_stimulus_folder_given_is_used_and_checked_by_its_manifest(tmp_path):
    import hashlib
    import json as jsonlib

    folder = tmp_path / "set"
    folder.mkdir()
    assert clapview("stimuli", "generate", "--dir", str(folder)).returncode == 0
    shipped, same, other = (tmp_path / f"{n}.png" for n in ("shipped", "same", "other"))
    frame = ["snapshot", "--condition", "ii", "--frame", "300", "--size", "160x128"]
    assert clapview(*frame, "--out", str(shipped)).returncode == 0
    assert clapview(*frame, "--stimuli", str(folder), "--out", str(same)).returncode == 0
    assert same.read_bytes() == shipped.read_bytes()  # the regenerated set is the shipped one
    # a set whose 1/f file holds another series (its manifest updated to match) is the one used
    manifest = jsonlib.loads((folder / "manifest.json").read_text())
    data = (folder / "beta0.txt").read_bytes()
    (folder / "beta1.txt").write_bytes(data)
    for entry in manifest["series"]:
        if entry["beta"] == 1.0:
            entry["sha256"] = hashlib.sha256(data).hexdigest()
    (folder / "manifest.json").write_text(jsonlib.dumps(manifest))
    assert clapview(*frame, "--stimuli", str(folder), "--out", str(other)).returncode == 0
    assert other.read_bytes() != shipped.read_bytes()
    # a file changed behind its manifest's back is refused
    (folder / "beta1.txt").write_bytes(data.replace(b"0", b"1", 1))
    refused = clapview(*frame, "--stimuli", str(folder), "--out", str(tmp_path / "x.png"))
    assert refused.returncode == 2 and "does not match its checksum" in refused.stderr
    assert not (tmp_path / "x.png").exists()


def test_the_command_lines_functions_are_short():
    """A builder a command group, a function a command: none over 80 lines, so each reads
    on one screen."""
    import ast
    from pathlib import Path

    long = [f"{path.name}:{node.name} {node.end_lineno - node.lineno + 1} lines"
            for path in sorted((Path(__file__).parents[1] / "clapview" / "cli").glob("*.py"))
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno >= 80]
    assert long == []


@pytest.mark.parametrize("written", ["LK1", "\uff2c\uff2b\uff11", " LK1 ", "LK1\u3000"])
def test_a_participant_id_that_looks_like_another_is_the_same_id(written):
    """The lab's --participant as the web server takes an id (values.participant_id)."""
    from clapview.cli.parsers import build_parser

    args = build_parser().parse_args(["experiment", "run", "exp2", "--participant", written,
                                      "--data", "x.db"])
    assert args.participant == "LK1"
