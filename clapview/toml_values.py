"""TOML's types as a one-line refusal names them, for every TOML file clapview reads
(protocols, motions, stimulus sets, monitor profiles, factor names): what a field must be
and what it was given, "duration_s must be a number, got a string"."""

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
