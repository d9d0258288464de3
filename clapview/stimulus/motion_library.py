"""Motions as data: the TOML descriptions in clapview/motions/ (and any a user writes),
read into clapview.model.rhythm's RhythmicMotion.

`clap` is built in (rhythm.CLAP, the paper's eq. 1-4 in code, so its frames keep their
bits); motions/clap.toml describes it in the same language, a test holding the two equal,
and is the template for a new motion. docs/motions.md ("Writing a motion") explains every key.
"""

import functools
import math
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path

from clapview import values
from clapview.errors import ClapviewError
from clapview.model import rhythm

BUILT_IN = ("clap", "wave", "drum", "nod")
DEFAULT = "clap"
BODY_PARTS = ("torso", "neck", "head", "upper_arm_l", "upper_arm_r", "forearm_l",
              "forearm_r", "hand_l", "hand_r")
TOP = {"name": str, "description": str, "period_s": float, "amplitude": float,
       "amplitude_unit": str, "hand_l": dict, "hand_r": dict}
TOP_OPTIONAL = {"head": dict, "prop": list, "touching": list}
PATH_KEYS = {"waveform": str, "axis": "vector", "scale": float, "hold": float,
             "phase": float, "strike": float}
HAND_KEYS = {"origin": "vector", "facing": "vector", "elbow_pole": "vector", **PATH_KEYS}
PROP_KEYS = {"name": str, "center": "vector", "half_extents": "vector",
             "corner_radius": float, "colour": "vector"}


def builtin_text(name):
    """The shipped TOML of a built-in motion."""
    return (resources.files("clapview") / "motions" / f"{name}.toml").read_text("utf-8")


@functools.lru_cache(maxsize=None)
def _builtin(name):
    """A built-in motion, read once (a set's tasks and a protocol's trials ask again)."""
    if name == "clap":
        return rhythm.CLAP
    return parse(tomllib.loads(builtin_text(name)), f"built-in {name}")


def load(name_or_path):
    """A built-in motion by name, or the motion a TOML file describes."""
    key = str(name_or_path).strip()
    if key.lower() in BUILT_IN:
        return _builtin(key.lower())
    path = Path(key)
    if path.suffix.lower() != ".toml":
        raise ClapviewError(f"unknown motion {key!r}: use one of {', '.join(BUILT_IN)} "
                            "or a motion's .toml file")
    from clapview.files import check_input, not_text

    check_input(path, "motion file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise not_text(path, "a motion file is TOML") from None
    except OSError as error:
        raise ClapviewError(f"cannot read the motion file {path}: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise ClapviewError(f"the motion file {path} is not valid TOML: {error}") from None
    return parse(data, str(path))


def _fail(source, key, what):
    raise ClapviewError(f"motion {source}: {key}: {what}")


def _value(source, key, value, kind):
    if kind == "vector":
        if not isinstance(value, list):
            _fail(source, key, f"must be an array of three numbers [x, y, z], got "
                               f"{values.given(value)}")
        if len(value) != 3 or not all(values.is_a(v, float) and math.isfinite(v)
                                      for v in value):
            _fail(source, key, "must be three finite numbers [x, y, z]")
        return tuple(float(v) for v in value)
    if not values.is_a(value, kind):
        _fail(source, key, f"must be {values.wanted(kind)}, got "
                           f"{values.given(value)}")
    if kind is float:
        if not math.isfinite(value):
            _fail(source, key, "must be a finite number")
        return float(value)
    return value


def _table(source, prefix, data, keys, required):
    if not isinstance(data, dict):
        _fail(source, prefix.rstrip(".") or "the file", f"must be a table, got "
                                                         f"{values.given(data)}")
    unknown = sorted(set(data) - set(keys))
    if unknown:
        _fail(source, f"{prefix}{unknown[0]}", f"unknown key (use {', '.join(keys)})")
    missing = [k for k in required if k not in data]
    if missing:
        _fail(source, f"{prefix}{missing[0]}", "is missing")
    return {k: _value(source, prefix + k, v, keys[k]) for k, v in data.items()}


def _unit(source, key, vector):
    length = math.sqrt(sum(v * v for v in vector))
    if length < 1e-9:
        _fail(source, key, "must not be zero")
    return tuple(v / length for v in vector)


def _path(source, prefix, data):
    # the paper's raised sine is the default family of an effector that moves (one given
    # an axis or a scale); one given neither rests
    moving = "axis" in data or "scale" in data
    waveform = data.get("waveform", "raised_sine" if moving else "rest")
    if waveform not in rhythm.WAVEFORMS:
        _fail(source, prefix + "waveform", f"{waveform!r}: use one of "
              + ", ".join(rhythm.WAVEFORMS))
    moves = waveform != "rest"
    if moves and "axis" not in data:
        _fail(source, prefix + "axis", f"is missing (a {waveform} moves along or about it)")
    if moves and "scale" not in data:
        _fail(source, prefix + "scale", "is missing")
    phase, strike = data.get("phase", 0.0), data.get("strike", 0.25)
    if not 0 <= phase < 1:
        _fail(source, prefix + "phase", "is in cycles, 0 <= phase < 1")
    if not 0 < strike < 1:
        _fail(source, prefix + "strike", "is a share of the cycle, 0 < strike < 1")
    hold = data.get("hold")
    if hold is not None and hold < 0:
        _fail(source, prefix + "hold", "must be >= 0")
    axis = _unit(source, prefix + "axis", data["axis"]) if "axis" in data else (0.0,) * 3
    return rhythm.Path(waveform, axis, data.get("scale", 0.0), hold, phase, strike)


def parse(data, source):
    """A RhythmicMotion from a motion TOML's table; every mistake one ClapviewError naming
    the file (`source`) and the key."""
    top = _table(source, "", data, {**TOP, **TOP_OPTIONAL}, TOP)
    if top["period_s"] <= 0:
        _fail(source, "period_s", "must be > 0 (the mean cycle T_avg, seconds)")
    if top["amplitude"] <= 0:
        _fail(source, "amplitude", "must be > 0 (the mean excursion A_avg)")
    if top["amplitude_unit"] not in rhythm.AMPLITUDE_UNITS:
        _fail(source, "amplitude_unit", "use one of " + ", ".join(rhythm.AMPLITUDE_UNITS))
    hands = []
    for side in ("hand_l", "hand_r"):
        table = _table(source, side + ".", top[side], HAND_KEYS,
                       ("origin", "facing", "elbow_pole"))
        hands.append(rhythm.Hand(table["origin"], _path(source, side + ".", table),
                                 _unit(source, side + ".facing", table["facing"]),
                                 table["elbow_pole"]))
    head = None
    if "head" in top:
        table = _table(source, "head.", top["head"], PATH_KEYS, ())
        head = _path(source, "head.", table)
    props = tuple(_prop(source, k, table) for k, table in enumerate(top.get("prop", [])))
    names = BODY_PARTS + tuple(p.name for p in props)
    touching = []
    for k, pair in enumerate(top.get("touching", [])):
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(p, str) and p in names for p in pair)):
            _fail(source, f"touching[{k}]", "is a pair of part names: " + ", ".join(names))
        touching.append(frozenset(pair))
    motion = rhythm.RhythmicMotion(
        top["name"], top["description"], top["period_s"], top["amplitude"],
        top["amplitude_unit"], tuple(hands), head, props, frozenset(touching), source)
    if not motion.moving_parts:
        _fail(source, "hand_l", "nothing moves: give a hand or the head a waveform")
    return motion


def _prop(source, k, data):
    prefix = f"prop[{k}]."
    table = _table(source, prefix, data, PROP_KEYS, tuple(PROP_KEYS))
    if table["name"] in BODY_PARTS:
        _fail(source, prefix + "name", f"{table['name']!r} is a part of the body")
    if not all(0 <= c <= 1 for c in table["colour"]):
        _fail(source, prefix + "colour", "is red, green, blue in 0..1")
    if table["corner_radius"] < 0 or min(table["half_extents"]) <= table["corner_radius"]:
        _fail(source, prefix + "half_extents", "must exceed corner_radius (>= 0)")
    return rhythm.Prop(table["name"], table["center"], table["half_extents"],
                       table["corner_radius"], table["colour"])


def same_motion(a, b):
    """Whether two motions move alike (everything but where they were read from)."""
    return replace(a, source="") == replace(b, source="")


def summary(motion):
    """A motion's description as plain data: what moves, T_avg, A_avg, its 535 cycles'
    length at T_avg, and where it was read from."""
    from clapview.model.noise import CLAP_COUNT

    return {"name": motion.name, "description": motion.description,
            "moves": motion.moving_parts, "period_s": motion.mean_period_s,
            "amplitude": motion.mean_amplitude, "amplitude_unit": motion.amplitude_unit,
            "cycles": CLAP_COUNT, "duration_s": round(CLAP_COUNT * motion.mean_period_s, 6),
            "props": [p.name for p in motion.props], "source": motion.source}


def check_report(motion, magnitude="large", phases=24):
    """check's findings as plain data (what `clapview motions --check` prints), with the
    joints' limits and their source."""
    from clapview.model import joints

    found = check(motion, magnitude, phases)
    return {"magnitude": magnitude, "poses": found.poses, "smallest_gap": found.smallest_gap,
            "closest_pair": list(found.closest_pair[:2]),
            "touching_gaps": {" ".join(k): v for k, v in found.touching_gaps.items()},
            "joint_ranges_deg": found.angle_ranges,
            "limits_deg": {k: joints.LIMITS_DEG[k] for k in found.angle_ranges},
            "limits_source": joints.LIMITS_SOURCE, "ok": found.ok}


def check(motion, magnitude="large", phases=24):
    """model.motion_check.check of `motion` over every table-1 condition at `magnitude`,
    driven by the shipped series."""
    from clapview.model import conditions, motion_check
    from clapview.stimulus.schedules import Stimulus

    sequences = [Stimulus(c, magnitude, motion=motion).schedule().amplitudes
                 for c in conditions.CONDITION_IDS]
    return motion_check.check(motion, sequences, phases)
