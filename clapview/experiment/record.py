"""The participant record: who took part (the paper reports 9 men aged 21-24 for experiment
1 and 33 aged 19-24 for experiment 2). Age and sex are asked of everyone, each with
"prefer not to say"; a protocol adds its own fields in TOML:

    [[record]]
    name = "handedness"
    ja = "利き手"
    en = "Handedness"
    choices = ["right", "left", "both"]
    choices_ja = ["右", "左", "両手"]
    choices_en = ["Right", "Left", "Both"]

or, for a whole number, `kind = "number"` with `min` and `max`. Values are stored as text,
one row per field, the moment each is given."""

import random
import re
from dataclasses import dataclass

DECLINED = "prefer not to say"  # stored for a question the participant chose not to answer
DECLINED_TEXT = {"ja": "回答しない", "en": "Prefer not to say"}
NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")


@dataclass(frozen=True)
class Field:
    """One question of the record: a whole number in [low, high], or one of `choices`."""

    name: str
    question: dict  # lang -> question text
    kind: str  # "number" or "choice"
    choices: tuple = ()
    choice_text: dict = None  # lang -> the choices as shown
    low: int = 0
    high: int = 0

    def shown(self, value, lang):
        """A stored value as the participant saw it."""
        if value == DECLINED:
            return DECLINED_TEXT[lang]
        if self.kind == "choice" and value in self.choices:
            return self.choice_text[lang][self.choices.index(value)]
        return value  # a number, or a value this protocol does not list (typed-in data)

    def check(self, text):
        """The value to store for `text` typed or chosen, or None if it is not one."""
        if text == DECLINED:
            return DECLINED
        if self.kind == "choice":
            return text if text in self.choices else None
        if not re.fullmatch(r"\d{1,3}", text.strip()):
            return None
        number = int(text)
        return str(number) if self.low <= number <= self.high else None


STANDARD = (
    Field("age", {"ja": "年齢", "en": "Age"}, "number", low=16, high=120),
    Field("sex", {"ja": "性別", "en": "Sex"}, "choice", ("female", "male", "other"),
          {"ja": ("女性", "男性", "その他"), "en": ("Female", "Male", "Other")}),
)
KEYS = {"name", "ja", "en", "kind", "choices", "choices_ja", "choices_en", "min", "max"}


def parse(tables, fail):
    """The record's fields: STANDARD then the protocol's [[record]] tables; `fail(key,
    problem)` raises with the protocol's line."""
    fields = list(STANDARD)
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        fail("record", "record is a list of [[record]] tables")
    for table in tables:
        unknown = set(table) - KEYS
        if unknown:
            fail("record", f"unknown key {sorted(unknown)[0]!r} in [[record]] (keys: "
                           f"{', '.join(sorted(KEYS))})")
        name = table.get("name")
        if not isinstance(name, str) or not NAME.match(name):
            fail("record", "each [[record]] needs a name: lower case letters, digits, _")
        if name in {f.name for f in fields}:
            fail("record", f"the record field {name!r} is asked twice")
        question = {lang: table.get(lang, name) for lang in ("ja", "en")}
        if not all(isinstance(q, str) and q for q in question.values()):
            fail("record", f"record field {name!r}: ja and en are its question, as text")
        kind = table.get("kind", "choice")
        if kind == "number":
            low, high = table.get("min"), table.get("max")
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in (low, high)) \
                    or not 0 <= low <= high <= 999:
                fail("record", f"record field {name!r}: min and max are whole numbers, "
                               "0 <= min <= max <= 999")
            fields.append(Field(name, question, "number", low=low, high=high))
        elif kind == "choice":
            choices = table.get("choices")
            if not isinstance(choices, list) or not choices or not all(
                    isinstance(c, str) and c and c != DECLINED for c in choices) \
                    or len(set(choices)) != len(choices):
                fail("record", f"record field {name!r}: choices is a list of different texts")
            text = {}
            for lang in ("ja", "en"):
                shown = table.get(f"choices_{lang}", choices)
                if not isinstance(shown, list) or len(shown) != len(choices) or not all(
                        isinstance(c, str) and c for c in shown):
                    fail("record", f"record field {name!r}: choices_{lang} must give one "
                                   "text for each choice")
                text[lang] = tuple(shown)
            fields.append(Field(name, question, "choice", tuple(choices), text))
        else:
            fail("record", f"record field {name!r}: kind is \"choice\" or \"number\"")
    return tuple(fields)


def simulated_value(field, seed):
    """What a simulated participant answers: seeded, the paper's ages (19-24) for age."""
    rng = random.Random(f"{seed}:record:{field.name}")
    if field.name == "age":
        return str(rng.randint(19, 24))
    if field.kind == "number":
        return str(rng.randint(field.low, field.high))
    return rng.choice(field.choices + (DECLINED,))
