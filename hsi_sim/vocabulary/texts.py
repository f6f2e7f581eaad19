"""Instruction texts: templates with verb and object synonyms, LINGO style (the corpus labels its
segments with them, the planner matches and writes them, the evaluation phrases its trials).

Each motion type has a few sentence forms; ``{obj}`` is filled with a synonym of the object's
category ("couch" for a sofa, "mug" for a cup). ``phrasings(motion_type, category)`` lists all
of them; a fixed share (every 5th phrasing of each motion type, by template order) is held out
of training so that generalization to unseen wordings can be measured.
"""

from __future__ import annotations

import numpy as np

#: object category -> words a person would use for it (the first is the plain name)
SYNONYMS: dict[str, tuple[str, ...]] = {
    "sofa": ("sofa", "couch", "settee"), "armchair": ("armchair", "easy chair"), "bed": ("bed",),
    "chair": ("chair", "seat"), "office_chair": ("office chair", "desk chair", "chair"), "stool": ("stool",),
    "bar_stool": ("bar stool", "high stool", "stool"), "dining_table": ("dining table", "table"),
    "coffee_table": ("coffee table", "low table"), "side_table": ("side table", "small table"),
    "nightstand": ("nightstand", "bedside table"), "desk": ("desk", "work desk"), "bookshelf": ("bookshelf", "shelf"),
    "wardrobe": ("wardrobe", "closet"), "cabinet": ("cabinet", "sideboard"), "kitchen_counter": ("counter", "kitchen counter", "worktop"),
    "kitchen_island": ("kitchen island", "island"), "fridge": ("fridge", "refrigerator"), "tv_stand": ("TV stand", "TV"),
    "shop_shelf": ("shelf", "shop shelf"), "display_rack": ("display rack", "rack"), "checkout_counter": ("checkout", "counter"),
    "plant": ("plant", "pot plant"), "lamp": ("lamp", "floor lamp"),
    "cup": ("cup", "mug"), "mug": ("mug", "cup"), "glass": ("glass",), "bottle": ("bottle",), "can": ("can", "soda can"),
    "bowl": ("bowl",), "plate": ("plate", "dish"), "kettle": ("kettle",), "vase": ("vase",), "jar": ("jar",),
    "apple": ("apple",), "orange": ("orange",), "banana": ("banana",), "cereal_box": ("cereal box", "box of cereal"),
    "book": ("book", "novel"), "phone": ("phone", "mobile phone", "smartphone"), "remote": ("remote", "remote control"),
    "gamepad": ("gamepad", "controller", "game controller"), "laptop": ("laptop", "notebook computer"),
    "keyboard": ("keyboard",), "mouse": ("mouse", "computer mouse"), "pen": ("pen",), "box": ("box", "carton"),
    "toy": ("toy",), "pillow": ("pillow", "cushion"), "towel": ("towel",),
}

#: motion type -> sentence forms ({obj}: an object word; {dest}: a destination word)
TEMPLATES: dict[str, tuple[str, ...]] = {
    "walk": ("walk to the {obj}", "go to the {obj}", "head over to the {obj}", "walk over to the {obj}",
             "make your way to the {obj}", "approach the {obj}", "move towards the {obj}", "stroll to the {obj}",
             "get to the {obj}", "walk up to the {obj}"),
    "walk_free": ("walk forward", "take a walk", "walk around", "go for a short walk", "walk a few steps",
                  "walk ahead", "keep walking", "walk across the room", "move forward", "wander around"),
    "sit_down": ("sit on the {obj}", "take a seat on the {obj}", "have a seat on the {obj}", "sit down on the {obj}",
                 "sit down", "take a seat", "settle down on the {obj}", "rest on the {obj}", "sit yourself on the {obj}",
                 "plop down on the {obj}"),
    "stand_up": ("stand up", "get up", "get up from the {obj}", "stand up from the {obj}", "rise from the {obj}",
                 "stand", "get back on your feet", "leave the {obj}", "get off the {obj}", "rise to your feet"),
    "lie_down": ("lie down on the {obj}", "lie on the {obj}", "lie down", "take a nap on the {obj}",
                 "stretch out on the {obj}", "rest lying on the {obj}", "lay down on the {obj}", "recline on the {obj}",
                 "have a lie-down on the {obj}", "get into the {obj}"),
    "get_up": ("get up", "get up from the {obj}", "get out of the {obj}", "rise from the {obj}", "stand up",
               "get off the {obj}", "leave the {obj}", "sit up and stand", "wake up and get up", "climb off the {obj}"),
    "pick_up": ("pick up the {obj}", "grab the {obj}", "take the {obj}", "get the {obj}", "lift the {obj}",
                "pick the {obj} up", "reach for the {obj} and pick it up", "collect the {obj}", "fetch the {obj}",
                "grasp the {obj}"),
    "put_down": ("put the {obj} on the {dest}", "place the {obj} on the {dest}", "put down the {obj}",
                 "set the {obj} down on the {dest}", "leave the {obj} on the {dest}", "put it on the {dest}",
                 "drop off the {obj} on the {dest}", "put the {obj} down", "lay the {obj} on the {dest}",
                 "set it on the {dest}"),
    "carry": ("carry the {obj} to the {dest}", "bring the {obj} to the {dest}", "take the {obj} over to the {dest}",
              "walk to the {dest} with the {obj}", "carry it to the {dest}", "bring it over to the {dest}",
              "move the {obj} to the {dest}", "take it to the {dest}", "walk the {obj} over to the {dest}",
              "transport the {obj} to the {dest}"),
    "drink": ("drink from the {obj}", "take a sip from the {obj}", "have a drink", "drink", "sip from the {obj}",
              "drink some water", "have a sip", "take a drink from the {obj}", "drink out of the {obj}", "quench your thirst"),
    "eat": ("eat the {obj}", "take a bite of the {obj}", "have a bite", "eat", "eat some of the {obj}",
            "munch on the {obj}", "snack on the {obj}", "have a snack", "bite into the {obj}", "nibble the {obj}"),
    "read": ("read the {obj}", "read a book", "look through the {obj}", "read for a while", "browse the {obj}",
             "flip through the {obj}", "open the {obj} and read", "study the {obj}", "skim the {obj}", "read a page"),
    "phone_call": ("make a phone call", "call someone on the {obj}", "answer the {obj}", "talk on the {obj}",
                   "hold the {obj} to your ear", "take a call", "phone a friend", "make a call", "speak on the {obj}",
                   "have a phone conversation"),
    "play_gamepad": ("play a game on the {obj}", "play with the {obj}", "play video games", "use the {obj}",
                     "press buttons on the {obj}", "game with the {obj}", "play a round", "hold the {obj} and play",
                     "play on the controller", "enjoy a video game"),
    "type_laptop": ("type on the {obj}", "use the {obj}", "work on the {obj}", "type something", "write an email",
                    "tap on the keyboard", "do some typing", "work at the {obj}", "type a message", "use the computer"),
    "use_remote": ("use the {obj}", "change the channel", "point the {obj} at the TV", "press the {obj}",
                   "switch the TV on", "flip channels", "turn up the volume", "use the remote control",
                   "click the {obj}", "zap through channels"),
    "wipe": ("wipe the {dest}", "clean the {dest}", "wipe down the {dest}", "clean up", "wipe the surface",
             "polish the {dest}", "dust the {dest}", "scrub the {dest}", "give the {dest} a wipe", "tidy the {dest}"),
    "pour": ("pour from the {obj}", "pour a drink", "pour water", "pour some into a glass", "tip the {obj}",
             "pour it out", "fill a cup", "pour from the {obj} into a cup", "serve a drink", "empty the {obj}"),
    "reach": ("touch the {obj}", "reach out to the {obj}", "put your hand on the {obj}", "reach for the {obj}",
              "lay a hand on the {obj}", "tap the {obj}", "feel the {obj}", "reach over to the {obj}",
              "touch the top of the {obj}", "stretch a hand to the {obj}"),
    "turn": ("turn around", "turn", "face the other way", "turn on the spot", "spin round", "about-face",
             "turn to the side", "change direction", "turn your body", "swing round"),
    "idle": ("stand still", "wait", "stand and wait", "pause for a moment", "stay where you are",
             "stand there", "hold still", "wait a moment", "relax standing", "take a breather"),
    "wave": ("wave", "wave your hand", "wave hello", "wave goodbye", "give a wave", "wave at someone",
             "say hi with a wave", "wave to a friend", "greet someone with a wave", "wave your arm"),
    "raise_hand": ("raise your hand", "put your hand up", "raise a hand", "lift your hand", "hold up your hand",
                   "raise your arm", "put a hand in the air", "reach up", "raise both hands", "hands up"),
    "bow": ("bow", "take a bow", "bow politely", "bow down", "make a bow", "bow to someone", "give a bow",
            "bow your head", "bend forward in a bow", "greet with a bow"),
    "point": ("point at the {obj}", "point over there", "point", "point forward", "point to the {obj}",
              "show the {obj} with your finger", "point your finger", "indicate the {obj}", "point ahead", "point somewhere"),
    "stretch": ("stretch", "stretch your arms", "do a stretch", "stretch out", "stretch your body", "limber up",
                "stretch your back", "reach up and stretch", "have a good stretch", "loosen up"),
    "look_around": ("look around", "look around the room", "glance around", "look left and right", "take a look around",
                    "scan the room", "look about", "survey the room", "check your surroundings", "look over your shoulder"),
    "squat": ("squat", "squat down", "crouch", "crouch down", "do a squat", "bend your knees", "get low",
              "squat and stand up", "kneel down briefly", "hunker down"),
}

HELD_OUT_EVERY = 5  # every 5th phrasing of each motion type is kept out of training


def phrasings(motion_type: str, obj: str | None = None, dest: str | None = None, split: str = "train") -> list[str]:
    """All texts for ``motion_type`` with the synonyms of ``obj`` / ``dest`` (categories) filled in.

    ``split="train"`` leaves out the held-out template forms, ``"heldout"`` returns only them,
    ``"all"`` returns everything."""
    if motion_type not in TEMPLATES:
        raise ValueError(f"no texts for motion type {motion_type!r}; known: {', '.join(TEMPLATES)}")
    forms = TEMPLATES[motion_type]
    keep = {"train": [f for i, f in enumerate(forms) if i % HELD_OUT_EVERY != HELD_OUT_EVERY - 1],
            "heldout": [f for i, f in enumerate(forms) if i % HELD_OUT_EVERY == HELD_OUT_EVERY - 1],
            "all": list(forms)}[split]
    objs = SYNONYMS.get(obj, (obj.replace("_", " "),)) if obj else ("thing",)
    dests = SYNONYMS.get(dest, (dest.replace("_", " "),)) if dest else ("table",)
    out = []
    for form in keep:
        for o in (objs if "{obj}" in form else objs[:1]):
            for d in (dests if "{dest}" in form else dests[:1]):
                text = form.format(obj=o, dest=d)
                if text not in out:
                    out.append(text)
    return out


def sample_texts(motion_type: str, rng: np.random.Generator, obj: str | None = None, dest: str | None = None,
                 count: int = 3, split: str = "train") -> list[str]:
    """``count`` distinct paraphrases (fewer when there are not that many), the first the main text."""
    options = phrasings(motion_type, obj, dest, split)
    picks = rng.choice(len(options), size=min(count, len(options)), replace=False)
    return [options[i] for i in picks]
