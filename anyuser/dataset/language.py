"""Instructions in words: many phrasings per intent, constraints that change the labels, and a
held-out set of phrasings that only the test split uses.

A phrasing is a template with slots (``{verb}``, ``{obj}``, ``{where}``) filled from word
lists; its id (``intent:index``) is stored with each sample. Every fifth template of each
intent is held out for the test split.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VERBS = {
    "floor": ["mop", "clean", "wipe", "scrub", "go over", "vacuum"],
    "table": ["wipe", "clean", "scrub", "go over", "polish"],
}

TEMPLATES: dict[str, list[str]] = {
    "path": [
        "{verb} along this line",
        "follow the path I drew and {verb} it",
        "{verb} along here",
        "please {verb} the way I sketched",
        "go this way and {verb} as you go",
        "{verb} this route",
        "trace my line with the mop",
        "{verb} where I drew, keep to the line",
        "drive along the stroke",
        "take this path",
        "can you {verb} along this",
        "{verb} the strip I marked",
        "move along my drawing",
        "{verb} along the line, turns included",
        "just follow the line",
    ],
    "area": [
        "{verb} this area",
        "{verb} inside the shape",
        "{verb} everything I circled",
        "please {verb} the region I outlined",
        "{verb} this patch",
        "cover this whole area",
        "{verb} in here",
        "do the part inside the loop",
        "{verb} the marked zone",
        "{verb} within the outline",
        "give this spot a good {verb}",
        "{verb} the space I drew around",
        "clean up this corner of the {room}",
        "{verb} all of it inside the line",
        "take care of this area",
    ],
    "sweep": [
        "{verb} this way",
        "sweep along the arrow",
        "{verb} the table in this direction",
        "wipe across here, following the arrow",
        "push the crumbs this way",
        "{verb} from here to there",
        "sweep it over that way",
        "{verb} this strip in the arrow's direction",
        "brush the top along my arrow",
        "swipe the table like this",
        "{verb} along the arrow, beside the things",
        "clear this part toward the tip",
        "{verb} in the direction I drew",
        "a quick {verb} this way, please",
        "sweep toward where the arrow points",
    ],
    "interaction": [
        "is there room under the {obj}?",
        "check under the {obj}",
        "can you get under the {obj}?",
        "see if you fit under the {obj}",
        "look under the {obj}",
        "{verb} under the {obj} if you can",
        "how much space is under the {obj}?",
        "go check beneath the {obj}",
        "try to reach under the {obj}",
        "is it clear under the {obj}?",
        "find out whether you can pass under the {obj}",
        "check the gap below the {obj}",
        "see what is under the {obj}",
        "get under the {obj} and {verb}",
        "measure the space under the {obj}",
    ],
    # constraints: the words change what the labels are
    "avoid": [
        "avoid the {obj}",
        "but not the {obj}",
        "stay off the {obj}",
        "skip the {obj}",
        "leave the {obj} alone",
        "do not touch the {obj}",
        "keep away from the {obj}",
        "everything except the {obj}",
        "go around the {obj}",
        "not on the {obj}",
    ],
    "no_under": [
        "don't go under the {obj}, just up to it",
        "stop at the {obj}",
        "only up to the {obj}",
        "do not go beneath the {obj}",
        "stop before the {obj}",
        "no need to check under the {obj}",
        "just to the edge of the {obj}",
        "go up to the {obj} and stop",
        "not under the {obj}",
        "stay out from under the {obj}",
    ],
    "half": [
        "only the {side} half",
        "just the {side} half of it",
        "{verb} the {side} half only",
        "the {side} side only",
        "only do the {side} part",
        "just the {side} side",
        "{verb} only the {side} half",
        "the {side} half, please",
        "half of it: the {side} one",
        "keep to the {side} half",
    ],
}
HOLDOUT_EVERY = 5


@dataclass(frozen=True)
class Phrase:
    """A chosen instruction: its text and the template it came from."""

    text: str
    template_id: str


def phrase(
    intent: str,
    rng: np.random.Generator,
    *,
    split: str,
    plane: str = "floor",
    obj: str = "table",
    side: str = "left",
    room: str = "room",
) -> Phrase:
    """One phrasing of an intent (test samples also draw from the held-out templates)."""
    n = len(TEMPLATES[intent])
    held = [i for i in range(n) if i % HOLDOUT_EVERY == HOLDOUT_EVERY - 1]
    seen = [i for i in range(n) if i % HOLDOUT_EVERY != HOLDOUT_EVERY - 1]
    # train and val never see a held-out phrasing; test uses them half of the time
    k = int(rng.choice(held if split == "test" and rng.random() < 0.5 else seen))
    text = TEMPLATES[intent][k].format(
        verb=str(rng.choice(VERBS[plane])), obj=obj.replace("_", " "), side=side, room=room.replace("_", " ")
    )
    return Phrase(text, f"{intent}:{k}")


def held_out(template_id: str) -> bool:
    _intent, k = template_id.split(":")
    return int(k) % HOLDOUT_EVERY == HOLDOUT_EVERY - 1
