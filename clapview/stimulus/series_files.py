"""The shipped noise series: text files in the top-level stimuli/ folder and a manifest
with checksums.

Generation is a pure function of (beta, base seed); this module only reads, writes and
verifies the files (SPEC section 3).
"""

import hashlib
import json
from pathlib import Path

import numpy as np

from clapview import shipped
from clapview.errors import ClapviewError
from clapview.files import check_output_file, make_folder, write_atomic
from clapview.model import noise

BASE_SEED = 20090  # recorded base seed; each series takes the first passing seed from here
SHIPPED_BETAS = (0.0, 1.0, 2.0)
MANIFEST = "manifest.json"
METHOD = (
    "Kasdin filter, paper eq. 7-8: h(0)=1, h(l)=h(l-1)(beta/2+l-1)/l for l=0..N; "
    "D = full convolution of numpy.random.default_rng(seed).standard_normal(n+N) with h; "
    "scaled to mean 0, population variance 1"
)


def shipped_dir():
    """The folder of the shipped stimuli (clapview.shipped)."""
    return shipped.folder("stimuli")


_chosen = None  # the folder --stimuli chose for this process, or None: the shipped one


def use(directory):
    """Take the series from `directory` (--stimuli) for the rest of this process: a folder
    with a manifest; each series is checked against the manifest's checksum as it loads."""
    global _chosen
    path = Path(directory)
    if not path.is_dir():
        raise ClapviewError(f"--stimuli {directory}: " + (
            "not a folder" if path.exists() else "no such folder"))
    read_manifest(path)
    _chosen = path.resolve()


def series_dir():
    """Where the series come from: --stimuli's folder, else the shipped one."""
    return _chosen or shipped_dir()


def series_file_name(beta):
    return f"beta{beta:g}.txt"


def series_text(beta, seed, series):
    """A human-readable file: a commented header, then one value per line, round-trip exact."""
    header = [
        "# clapview 1/f^beta noise series D_beta(n) (Yamada, Sato, Asoh eq. 7-8)",
        f"# beta = {beta:g}",
        f"# seed = {seed}",
        f"# n = {len(series)}",
        f"# taps N = {noise.FILTER_LENGTH}",
    ]
    return "\n".join(header + [repr(float(value)) for value in series]) + "\n"


def sha256(data):
    return hashlib.sha256(data).hexdigest()


def describe(beta, seed, series):
    """The manifest entry for one series."""
    data = series_text(beta, seed, series).encode()
    return {
        "beta": beta,
        "file": series_file_name(beta),
        "seed": seed,
        "n": len(series),
        "taps": noise.FILTER_LENGTH,
        "beta_fit_literal": float(noise.fit_beta_literal(series)),
        "beta_fit_exact": float(noise.fit_beta_exact(series)),
        "sha256": sha256(data),
    }


def generated_files(base_seed=BASE_SEED):
    """File name -> bytes for every shipped series and the manifest, made from scratch."""
    files, entries = {}, []
    for beta in SHIPPED_BETAS:
        seed = noise.first_passing_seed(beta, base_seed)
        series = noise.noise_series(beta, seed)
        files[series_file_name(beta)] = series_text(beta, seed, series).encode()
        entries.append(describe(beta, seed, series))
    manifest = {
        "method": METHOD,
        "base_seed": base_seed,
        "tolerance": noise.SHIPPED_TOLERANCE,
        "series": entries,
    }
    files[MANIFEST] = (json.dumps(manifest, indent=2) + "\n").encode()
    return files


def generate(directory, base_seed=BASE_SEED, force=False):
    """Write the series and manifest into `directory`; returns the paths written.

    A file already there with other contents is kept unless `force`: nothing is
    overwritten by surprise.
    """
    directory = Path(directory)
    files = generated_files(base_seed)
    if not force:
        for name, data in files.items():
            target = directory / name
            if target.exists() and (not target.is_file() or target.read_bytes() != data):
                raise ClapviewError(
                    f"{target} exists with other contents; use --force to replace it"
                )
    for name in files if directory.is_dir() else ():
        check_output_file(directory / name, "--dir")  # a folder in the way, say
    make_folder(directory)
    for name, data in files.items():
        write_atomic(directory / name, data)
    return [directory / name for name in files]


def read_manifest(directory):
    path = Path(directory) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
        entries = {float(entry["beta"]): entry for entry in manifest["series"]}
    except (FileNotFoundError, NotADirectoryError):
        raise ClapviewError(f"no stimulus manifest at {path}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ClapviewError(f"cannot read {path}: {error}") from None
    except (ValueError, KeyError, TypeError) as error:
        raise ClapviewError(f"{path} is not a clapview stimulus manifest ({error})") from None
    return manifest, entries


def _parse(path, data, expected_n):
    try:
        values = [
            float(line)
            for line in data.decode().splitlines()
            if line.strip() and not line.startswith("#")
        ]
    except (UnicodeDecodeError, ValueError) as error:
        raise ClapviewError(f"{path} is not a stimulus file ({error})") from None
    if len(values) != expected_n:
        raise ClapviewError(f"{path} holds {len(values)} values, its manifest says {expected_n}")
    return np.array(values)


def load_series(beta, directory=None):
    """The series for beta from `directory` (default: series_dir()), verified against the
    manifest's checksum."""
    return _load_entry(beta, directory)[1]


def _load_entry(beta, directory=None):
    """(the manifest's entry, the series) for beta, the file verified against its checksum."""
    directory = Path(directory) if directory else series_dir()
    _, entries = read_manifest(directory)
    if float(beta) not in entries:
        raise ClapviewError(f"no series for beta = {beta:g} in {directory}")
    entry = entries[float(beta)]
    path = directory / entry["file"]
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ClapviewError(f"cannot read {path}: {error.strerror}") from None
    if sha256(data) != entry["sha256"]:
        raise ClapviewError(
            f"{path} does not match its checksum in {MANIFEST}: it was edited or corrupted "
            "(`clapview stimuli generate` remakes it)"
        )
    return entry, _parse(path, data, entry["n"])


def series_for(beta, directory=None):
    """D_beta(n) for any beta >= 0: the shipped file where there is one, else generated
    from the recorded base seed by the shipped series' own rule."""
    return seeded_series(beta, directory)[1]


def seeded_series(beta, directory=None):
    """(seed, D_beta(n)) as series_for gives the series: the shipped file's seed (its
    manifest's), or the first passing seed from the base seed; (None, zeros) for no noise
    (condition (x): the zeros only set the clap count)."""
    if beta is None:
        return None, np.zeros(noise.CLAP_COUNT)
    if float(beta) in SHIPPED_BETAS:
        entry, series = _load_entry(beta, directory)
        return entry["seed"], series
    seed = noise.first_passing_seed(beta, BASE_SEED)
    return seed, noise.noise_series(beta, seed)


def check(directory=None):
    """Verify every series in the manifest: checksum, bit-for-bit regeneration, fits.

    Returns one dict per series (SPEC section 11's fields and the reasons it fails).
    """
    directory = Path(directory) if directory else shipped_dir()
    manifest, entries = read_manifest(directory)
    tolerance = float(manifest.get("tolerance", noise.SHIPPED_TOLERANCE))
    results = []
    for beta, entry in entries.items():
        problems = []
        result = {"beta": beta, "seed": entry["seed"], "n": entry["n"], "taps": entry["taps"]}
        try:
            series = load_series(beta, directory)
        except ClapviewError as error:
            problems.append(str(error))
            series = None
        if series is not None:
            result["beta_fit_literal"] = float(noise.fit_beta_literal(series))
            result["beta_fit_exact"] = float(noise.fit_beta_exact(series))
            regenerated = noise.noise_series(beta, entry["seed"], entry["n"], entry["taps"])
            if not np.array_equal(regenerated, series):
                problems.append("the file differs from the series its seed regenerates")
            if abs(result["beta_fit_exact"] - beta) > tolerance:
                problems.append(f"exact-spectrum fit is more than {tolerance} from beta")
            # the control surrogates the series drives (at the default seed, 0) keep what
            # each promises: |FFT| (phase), the values (shuffle), the variance (white)
            from clapview.model import surrogates

            result["controls"] = {}
            for control in surrogates.CONTROLS:
                made = surrogates.surrogate(series, control, 0)
                found = surrogates.check(series, control, 0, made)
                result["controls"][control] = "ok" if not found else "; ".join(found)
                problems += found
        result["sha256"] = entry["sha256"]
        result["ok"] = not problems
        result["problems"] = problems
        results.append(result)
    return results

