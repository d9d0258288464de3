"""Values as a user writes them, for the command line and every TOML file clapview reads
(protocols, motions, stimulus sets, monitor profiles, factor names): TOML's types as a
one-line refusal names them (what a field must be and what it was given, "duration_s must
be a number, got a string"), and a size in pixels, WIDTHxHEIGHT."""

import datetime

# tomllib's Python type for each TOML type, in the order a value is told apart: bool before
# int (True is an int to Python), datetime before date (a datetime is a date)
_GIVEN = ((bool, "true or false"), (int, "a whole number"), (float, "a decimal number"),
          (str, "a string"), (list, "an array"), (dict, "a table"),
          (datetime.datetime, "a date and time"), (datetime.date, "a date"),
          (datetime.time, "a time"))
_WANTED = {bool: "true or false", int: "a whole number", float: "a number", str: "a string",
           list: "an array", dict: "a table"}


def given(value):
    """The TOML type of a value tomllib read, as a sentence says it."""
    return next((name for kind, name in _GIVEN if isinstance(value, kind)),
                type(value).__name__)


def wanted(kind):
    """What a field of Python type `kind` (or a tuple of them) must be; int and float
    together, or float alone (it takes a whole number too), are "a number"."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds:
        kinds = tuple(k for k in kinds if k is not int)
    return " or ".join(_WANTED[k] for k in kinds)


def is_a(value, kind):
    """isinstance as TOML means it: true and false are not numbers, a whole number is a
    number wherever a float is wanted."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(value, bool):
        return bool in kinds
    return isinstance(value, kinds) or (float in kinds and isinstance(value, int))


def wrong_type(key, kind, value):
    """"KEY must be WANTED, got GIVEN"."""
    return f"{key} must be {wanted(kind)}, got {given(value)}"


# A frame or window side: 8K, within every driver's limit here (llvmpipe: 16384), and a
# POV-Ray frame of it is 200 MB, not the 30 GB a mistyped 99999x99999 would ask for
MAX_SIDE = 8192


def size(text):
    """'1280x1024' -> (1280, 1024), each side 1 to MAX_SIDE pixels; ValueError names what
    is wrong with any other text."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ValueError(
            f"a size is WIDTHxHEIGHT in pixels, e.g. 1280x1024, got {text!r}") from None
    if width <= 0 or height <= 0:
        raise ValueError(f"a size must be positive, got {text!r}")
    if max(width, height) > MAX_SIDE:
        raise ValueError(f"{text!r} is over the limit of {MAX_SIDE} pixels a side")
    return width, height


MAX_PARTICIPANT = 200  # characters of a participant id
# Unicode categories no id may hold: controls, format characters (zero-width spaces, soft
# hyphens, bidi overrides: invisible, or reordering what is shown), surrogates, private
# use, unassigned, and line or paragraph separators
_NOT_IN_AN_ID = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}


def participant_id(text):
    """A participant id as the lab and the web server both store it: NFKC-normalised (a
    fullwidth "ＬＫ１" is "LK1"), trimmed, each run of spaces one space; ValueError for an
    empty or over-long one, or one holding an invisible, control or bidi character (two
    ids that look alike would be two people)."""
    import unicodedata

    if not isinstance(text, str):
        raise ValueError("a participant id is text")
    for character in text:
        if unicodedata.category(character) in _NOT_IN_AN_ID:
            name = unicodedata.name(character, "a control character")
            raise ValueError(f"a participant id must be printable: it holds "
                             f"U+{ord(character):04X} ({name}), which is invisible or "
                             "reorders what is shown")
    normal = " ".join(unicodedata.normalize("NFKC", text).split())
    if not normal or len(normal) > MAX_PARTICIPANT:
        raise ValueError(f"a participant id is printable text of 1-{MAX_PARTICIPANT} "
                         "characters")
    return normal
