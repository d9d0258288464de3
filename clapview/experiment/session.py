"""One session's steps, from the database alone: no window, no clock (SPEC section 9).

A session is a plan's trials, each an animation then its sheet, then, in experiment 2, the
revision phase. Where it stands is read from storage every time, so the same code resumes
a session killed at any moment: the first trial whose sheet is not complete is next (its
presentation shown again in full unless one finished), a half-done sheet comes back with
its answers. The window (apps/experiment.py) shows what `next_step` names and hands the
participant's answers to `give`; tests drive it without one.
"""

import random
from typing import NamedTuple

from clapview.experiment import sheet
from clapview.experiment.reading import REVISION_TRIAL


class Step(NamedTuple):
    kind: str  # "present", "rate", "revise" or "finished"
    trial: object = None  # the Trial, for "present" and "rate"


class SessionSteps:
    """The steps of session `session_id` of `db` (a storage.Database)."""

    def __init__(self, db, session_id):
        self.db, self.id = db, session_id
        self.plan = db.session(session_id)["plan"]

    @property
    def fresh(self):
        """Nothing shown yet: the instructions come first."""
        return not any(self.db.presented(self.id, t.index) for t in self.plan.trials)

    def next_step(self):
        for trial in self.plan.trials:
            if not self.db.sheet_completed(self.id, trial.index, "single"):
                kind = "rate" if self.db.presented(self.id, trial.index) else "present"
                return Step(kind, trial)
        if self.plan.quad and not self.db.sheet_completed(self.id, REVISION_TRIAL, "revised"):
            return Step("revise")
        return Step("finished")

    def quadrant_trials(self):
        """Experiment 2's four trials in their places of the 2x2 (reading order)."""
        trials = {t.condition: t for t in self.plan.trials}
        return [trials[c] for c in self.plan.quad]

    def sheet(self, trial_index, phase="single"):
        """The sheet as it stands: {item: score}; a revised sheet starts from the first."""
        answers = self.db.answers(self.id, trial_index, "single")
        if phase == "revised":
            answers.update(self.db.answers(self.id, trial_index, "revised"))
        return answers

    def give(self, answers, trial_index, phase, item, score):
        """An answer to a sheet (`answers`, as `sheet` gave it): stored at once where it
        changes the sheet, and `answers` updated; a click on the point already chosen
        stores nothing."""
        if answers.get(item) != score:
            self.db.answer(self.id, trial_index, phase, item, score)
            answers[item] = score

    def complete(self, trial_index, phase="single"):
        self.db.complete_sheet(self.id, trial_index, phase)

    def finish(self):
        self.db.finish_session(self.id)


class SimulatedParticipant:
    """Seeded answers, one every few frames, through the same path as a real participant's.

    Scores and answering order depend only on (seed, trial, item), so a resumed simulated
    session gives the same answers and skips those already stored. At speed 1 an answer
    comes every third frame (a pace a window can show); --speed X makes the answers X
    times quicker too, up to one a frame."""

    FRAMES_AN_ANSWER = 3  # at speed 1

    def __init__(self, seed, speed=1.0):
        self.seed = seed
        self.frames_an_answer = max(1, round(self.FRAMES_AN_ANSWER / speed))
        self.wait = 0

    def score(self, trial, item, phase="single"):
        return random.Random(f"{self.seed}:{trial}:{item}:{phase}").choice(sheet.SCORES)

    def order(self, trial):
        items = list(sheet.ITEM_NUMBERS)
        random.Random(f"{self.seed}:{trial}:order").shuffle(items)
        return items

    def revisions(self):
        """(quadrant, item, new score) for a few items of the four sheets."""
        rng = random.Random(f"{self.seed}:revisions")
        return [(rng.randrange(4), rng.choice(sheet.ITEM_NUMBERS), rng.choice(sheet.SCORES))
                for _ in range(6)]

    def ready(self):
        """True on every frames_an_answer-th frame: time for the next answer."""
        self.wait = (self.wait + 1) % self.frames_an_answer
        return self.wait == 0
