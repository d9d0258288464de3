"""The paper's table 1 (ten conditions, three magnitudes) and its two experiments, as data."""

from dataclasses import dataclass

from clapview.errors import ClapviewError

MAGNITUDES = {"small": 7.5, "medium": 10.6, "large": 15.0}  # c_f, paper table 1(b)
TARGETS = {
    "A": "amplitude only",
    "B": "period only",
    "C": "both",
    "D": "none",
}


@dataclass(frozen=True)
class Condition:
    """One cell of paper table 1(a): which of T and A fluctuate, and with which beta."""

    id: str
    target: str  # A, B, C or D
    beta: float | None  # None for (x), which has no noise at all
    fluctuates_period: bool
    fluctuates_amplitude: bool

    @property
    def noisy(self):
        """Driven by a noise series (every condition but (x)): what a control surrogate
        replaces."""
        return self.beta is not None

    def period_coefficient(self, c_f):
        """T_f of paper eq. 5 at magnitude c_f."""
        return c_f if self.fluctuates_period else 0.0

    def amplitude_coefficient(self, c_f):
        """A_f of paper eq. 6 at magnitude c_f."""
        return c_f if self.fluctuates_amplitude else 0.0


def _table():
    rows = []
    numerals = iter(["i", "ii", "iii", "iv", "v", "vi", "vii", "viii", "ix"])
    for target, period, amplitude in (("A", False, True), ("B", True, False), ("C", True, True)):
        for beta in (0.0, 1.0, 2.0):
            rows.append(Condition(next(numerals), target, beta, period, amplitude))
    rows.append(Condition("x", "D", None, False, False))
    return tuple(rows)


CONDITIONS = _table()
CONDITION_IDS = tuple(c.id for c in CONDITIONS)
_BY_ID = {c.id: c for c in CONDITIONS}


def _look_up(table, key, what):
    try:
        return table[key.strip().lower()]
    except KeyError:
        raise ClapviewError(f"unknown {what} {key!r}: use one of {', '.join(table)}") from None


def condition(condition_id):
    """The condition with roman numeral `condition_id` (i ... x)."""
    return _look_up(_BY_ID, condition_id, "condition")


def magnitude(name):
    """c_f for a magnitude name (small, medium, large)."""
    return _look_up(MAGNITUDES, name, "magnitude")


def table_rows():
    """Table 1 as plain dictionaries, one per condition, for printing."""
    return [
        {
            "id": c.id,
            "target": c.target,
            "target_name": TARGETS[c.target],
            "beta": c.beta,
            "T_f": "c_f" if c.fluctuates_period else 0,
            "A_f": "c_f" if c.fluctuates_amplitude else 0,
        }
        for c in CONDITIONS
    ]


def split_token(token):
    """A protocol's condition: a table-1 id ("ii"), or one driven by a control surrogate of
    its series ("ii:phase"; clapview.model.surrogates). Returns (Condition, control or
    None); raises on an unknown id or control, or a control on (x), which has no noise."""
    from clapview.model.surrogates import CONTROLS

    cid, _, control = str(token).partition(":")
    chosen = condition(cid)
    if not control:
        if token != chosen.id:
            raise ClapviewError(f"unknown condition {token!r}: use one of "
                                f"{', '.join(CONDITION_IDS)}, or ID:CONTROL")
        return chosen, None
    if control not in CONTROLS:
        raise ClapviewError(f"{token!r}: the control is one of {', '.join(CONTROLS)}")
    if not chosen.noisy:
        raise ClapviewError(f"{token!r}: condition x has no noise, so a control does not "
                            "apply to it")
    if token != f"{chosen.id}:{control}":
        raise ClapviewError(f"unknown condition {token!r}: write it as "
                            f"{chosen.id}:{control}")
    return chosen, control


def token_order(token):
    """Sort key of condition tokens: table 1's order, each id's controls after it."""
    from clapview.model.surrogates import CONTROLS

    chosen, control = split_token(token)
    return CONDITION_IDS.index(chosen.id), -1 if control is None else CONTROLS.index(control)
