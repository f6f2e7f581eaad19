"""Instruction -> steps: a rule-based decomposer, and the seam where an LLM-based one plugs in.

An instruction is lower-cased, stripped of politeness ("please", "could you") and split into
clauses on ``,`` ``;`` ``and`` ``then`` ``and then`` ``after that`` (clauses that form one
corpus sentence with "and", such as "reach for the cup and pick it up", are joined back). Each
clause is matched in full against a table of patterns: every sentence form of the corpus
(``vocabulary.texts.TEMPLATES``) plus hand-written paraphrases ("grab the X", "have a seat on the
X", "bring X to Y" ...). Among the patterns that match, the most specific wins: the one whose
literal words cover most of the clause (ties: the earlier pattern, hand-written first). The
slots become :class:`Ref` phrases, split into a head and a qualifier ("the chair by the desk"
-> ``Ref("chair", near="desk")``). Steps name *what* to do; :mod:`hsi_sim.planner.planner`
grounds them in a scene.

Anything with a ``decompose(instruction) -> list[Step]`` method is a :class:`Decomposer`; an
LLM-based one can return steps built with :func:`steps_from_json`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from hsi_sim.errors import UserError
from hsi_sim.vocabulary.texts import TEMPLATES

#: step verbs that move the body to / onto something
MOVE_VERBS = ("walk", "walk_free", "turn", "idle", "sit", "lie", "stand", "pick_up", "put_down", "carry", "touch")
#: in-place actions with a hand-held object (corpus motion types) and "use" (chosen by the object's category)
HAND_HELD_VERBS = ("drink", "eat", "read_book", "phone_call", "play_gamepad", "type_laptop", "use_remote", "wipe",
                   "pour", "use")
#: in-place actions without an object (corpus motion types)
GESTURE_VERBS = ("wave_right_hand", "wave_left_hand", "wave_both_hands", "raise_right_hand", "raise_left_hand",
                 "raise_both_hands", "bow", "point", "stretch", "look_around", "squat")
VERBS = MOVE_VERBS + HAND_HELD_VERBS + GESTURE_VERBS

#: pronouns that refer to the held (else the last named) object / the last named place
PRONOUNS = ("it", "them", "this", "that", "this one", "that one")
PLACE_PRONOUNS = ("there", "over there", "here")


@dataclass(frozen=True)
class Ref:
    """A phrase naming an object: ``words`` (the head, "chair"; "it" for the held object) and an
    optional qualifier ``near`` ("desk" in "the chair by the desk": prefer the one nearest it)."""

    words: str
    near: str | None = None

    @property
    def is_pronoun(self) -> bool:
        return self.words in PRONOUNS

    @property
    def is_place_pronoun(self) -> bool:
        return self.words in PLACE_PRONOUNS


@dataclass(frozen=True)
class Step:
    """One thing to do: ``verb`` (one of :data:`VERBS`), the object and destination phrases,
    and the clause it came from."""

    verb: str
    obj: Ref | None = None
    dest: Ref | None = None
    clause: str = ""

    def __post_init__(self) -> None:
        if self.verb not in VERBS:
            raise ValueError(f"step verb {self.verb!r} is not one of {', '.join(VERBS)}")


@runtime_checkable
class Decomposer(Protocol):
    """Splits an instruction into steps (replace the default with an LLM-based one)."""

    def decompose(self, instruction: str) -> list[Step]: ...


def steps_from_json(items: list[dict]) -> list[Step]:
    """Steps from ``[{"verb": "pick_up", "obj": "cup", "obj_near": "table", "dest": ..., "dest_near": ...}]``
    (the shape an LLM decomposer can be asked to answer in)."""
    out = []
    for it in items:
        obj = Ref(_clean(it["obj"]), _clean(it["obj_near"]) if it.get("obj_near") else None) if it.get("obj") else None
        dest = Ref(_clean(it["dest"]), _clean(it["dest_near"]) if it.get("dest_near") else None) if it.get("dest") else None
        out.append(Step(str(it["verb"]), obj, dest, str(it.get("clause", ""))))
    return out


# -- the pattern table ---------------------------------------------------------------------------
_DET = r"(?:(?:the|a|an|your|my|this|that|some|one of the) )?"
#: corpus template key -> step verb
_TEMPLATE_VERB = {"walk": "walk", "walk_free": "walk_free", "sit_down": "sit", "stand_up": "stand", "lie_down": "lie",
                  "get_up": "stand", "pick_up": "pick_up", "put_down": "put_down", "carry": "carry", "drink": "drink",
                  "eat": "eat", "read": "read_book", "phone_call": "phone_call", "play_gamepad": "play_gamepad",
                  "type_laptop": "type_laptop", "use_remote": "use_remote", "wipe": "wipe", "pour": "pour",
                  "reach": "touch", "turn": "turn", "idle": "idle", "wave": "wave_right_hand",
                  "raise_hand": "raise_right_hand", "bow": "bow", "point": "point", "stretch": "stretch",
                  "look_around": "look_around", "squat": "squat"}

_SIT = r"(?:sit|sit down|sit back down|sit yourself|sit yourself down|take a seat|have a seat|be seated|seat yourself|settle|settle down|rest|plop down|perch)"
_LIE = r"(?:lie|lie down|lie back|lay|lay down|recline|stretch out|take a nap|nap|sleep|rest lying|have a lie-down|have a rest)"
_PICK = r"(?:pick up|grab|take|get|fetch|lift|lift up|collect|grasp|hold|retrieve|seize|take hold of|snatch|pick)"
_PUT = r"(?:put|place|set|lay|leave|drop|drop off|deposit|position)"
_ON = r"(?:on|onto|on top of|in|into|inside|at|upon)"
_CARRY = r"(?:carry|bring|take|move|transport|deliver|haul|walk)"
_NEAR = r"(?:by|near|next to|beside|close to|closest to|nearest to|nearest|at|on|in front of|from|in|under|behind)"

#: hand-written paraphrases (verb, pattern); {obj} / {dest} are slots
_PATTERNS: list[tuple[str, str]] = [
    ("walk", r"(?:walk|go|head|move|run|step|come|stroll|wander|travel|proceed|navigate|jog|hurry)(?: over| back| up)? "
             r"(?:to|towards|toward|up to|over to|near|next to|to the front of|in front of|close to|beside|by) {obj}"),
    ("walk", r"(?:approach|reach|go near|get close to|get closer to|get near|get near to|find) {obj}"),
    ("walk_free", r"(?:walk|go|move|step|head)(?: a bit| a little| straight| around| about| forward| ahead| on)*"),
    ("walk_free", r"(?:walk|go|move|step|head|come)(?: over| back)? (?:there|here|to the goal|to this spot|to that spot|"
                  r"to this point|to that point|to the spot|to the point|to the target)"),
    ("turn", r"turn(?: around| round| back| about)?"),
    ("sit", _SIT + r" (?:on|in|at|onto|into|upon) {obj}"),
    ("sit", r"(?:sit|sit down|take a seat|have a seat|be seated|seat yourself|sit yourself down)"),
    ("lie", _LIE + r" (?:on|in|onto|across|upon) {obj}"),
    ("lie", r"(?:lie|lie down|lay down|take a nap|have a nap|go to sleep|nap)"),
    ("lie", r"(?:go to bed|get into bed|get in bed)"),
    ("stand", r"(?:stand|stand up|get up|rise|rise up|get back up|stand back up|get to your feet|get on your feet)"),
    ("stand", r"(?:stand up|get up|rise|get out|climb|climb off|step off|get off|get down) (?:from|of|off)(?: of)? {obj}"),
    ("stand", r"(?:leave|get off|get out of|climb off|climb out of|step off) {obj}"),
    ("pick_up", _PICK + r" {obj}"),
    ("pick_up", r"(?:pick|lift|scoop) {obj} up"),
    ("pick_up", r"(?:pick up|grab|take|get|fetch|lift|grasp|pick something up|pick up something|take something)"),
    ("pick_up", r"reach for {obj} and pick it up"),
    ("pick_up", r"(?:go and|go|walk over and|come and) (?:pick up|grab|get|fetch|take) {obj}"),
    ("put_down", _PUT + r" {obj} " + _ON + r" {dest}"),
    ("put_down", _PUT + r" {obj} (?:down|back) " + _ON + r" {dest}"),
    ("put_down", r"(?:put|set|lay|place) down {obj} " + _ON + r" {dest}"),
    ("put_down", r"(?:put|set|lay|place|drop) {obj} (?:down|back)"),
    ("put_down", r"(?:put|set|lay|place) down {obj}"),
    ("put_down", r"(?:drop|release|let go of) {obj}"),
    ("put_down", r"(?:put|set|place) {obj} (?:there|over there|here)"),
    ("carry", _CARRY + r" {obj} (?:over )?(?:to|towards|toward|onto|over to|across to) {dest}"),
    ("carry", r"(?:walk|go|head) (?:over )?to {dest} (?:with|carrying|holding) {obj}"),
    ("touch", r"(?:touch|tap|pat|feel|put your hand on|place your hand on|lay a hand on|rest your hand on) {obj}"),
    ("touch", r"(?:reach out to|reach over to|reach towards|stretch a hand to|reach out and touch) {obj}"),
    ("drink", r"(?:drink|sip|take a sip|have a sip|take a drink|have a drink|drink some water|drink water)"
              r"(?: (?:from|out of|of)) {obj}"),
    ("drink", r"(?:drink|sip)(?: (?:some|a little))?(?: water| coffee| tea| juice)?"),
    ("eat", r"(?:eat|bite|bite into|munch|munch on|snack on|nibble|nibble on|chew|have a bite of|take a bite of|"
            r"eat some of|taste) {obj}"),
    ("eat", r"(?:eat|eat something|have a bite|have a snack|have something to eat|take a bite)"),
    ("read_book", r"(?:read|read in|look through|browse|flip through|leaf through|study|skim|look at|look into) {obj}"),
    ("read_book", r"(?:read|read something|read a book|read for a while|read a little)"),
    ("phone_call", r"(?:call|phone|ring)(?: someone| a friend| home| mom| a colleague)?(?: on {obj})?"),
    ("phone_call", r"(?:make|take|answer|have) a (?:phone )?call(?: on {obj})?"),
    ("phone_call", r"(?:talk|speak|chat) on {obj}"),
    ("play_gamepad", r"(?:play|play a game|play games|play video games|game)(?: (?:on|with) {obj})?"),
    ("type_laptop", r"(?:type|type something|write|write something|work|do some work)(?: (?:on|at|with) {obj})?"),
    ("use_remote", r"(?:change|switch) (?:the )?channels?(?: with {obj})?"),
    ("use_remote", r"(?:turn|switch) (?:on|off) the (?:tv|television)(?: with {obj})?"),
    ("use_remote", r"(?:turn|switch) the (?:tv|television) (?:on|off)(?: with {obj})?"),
    ("use_remote", r"(?:turn|change) (?:up |down )?the volume(?: with {obj})?"),
    ("wipe", r"(?:wipe|wipe down|wipe off|clean|clean up|dust|dust off|polish|scrub|tidy) {dest}"),
    ("wipe", r"(?:wipe|clean|dust|scrub|wipe up|clean up)"),
    ("pour", r"(?:pour|pour water|pour a drink|pour something|pour some water)(?: (?:from|out of|with)) {obj}"),
    ("pour", r"(?:pour|pour water|pour a drink|pour something|pour some water)"),
    ("use", r"(?:use|operate|play with|work on|hold) {obj}"),
    ("wave_left_hand", r"wave(?: with)? (?:your |the )?left (?:hand|arm)"),
    ("wave_both_hands", r"wave(?: with)? (?:both|your|the) (?:hands|arms)"),
    ("wave_both_hands", r"wave(?: with)? both (?:your )?(?:hands|arms)"),
    ("wave_right_hand", r"wave(?: with)?(?: your| the)?(?: right)? (?:hand|arm)"),
    ("wave_right_hand", r"(?:wave|wave hello|wave goodbye|wave hi|say hello|say hi|say goodbye|greet someone|greet)"),
    ("raise_left_hand", r"(?:raise|lift|put up|hold up) (?:your |the )?left (?:hand|arm)"),
    ("raise_left_hand", r"put (?:your |the )?left (?:hand|arm) up"),
    ("raise_both_hands", r"(?:raise|lift|put up|hold up) (?:both|your|the) (?:hands|arms)"),
    ("raise_both_hands", r"(?:raise|lift|put up|hold up) both (?:your |the )?(?:hands|arms)"),
    ("raise_both_hands", r"(?:put )?(?:your |both )?(?:hands|arms) up|put (?:your |both )?(?:hands|arms) in the air"),
    ("raise_right_hand", r"(?:raise|lift|put up|hold up) (?:your |a |the )?(?:right )?(?:hand|arm)"),
    ("raise_right_hand", r"put (?:your |a |the )?(?:right )?(?:hand|arm) (?:up|in the air)"),
    ("bow", r"(?:bow|take a bow|make a bow|give a bow|bow down|bow politely|bow deeply|bow your head)"),
    ("point", r"(?:point|point (?:at|to|towards|toward) {obj}|point (?:over there|there|ahead|forward|somewhere))"),
    ("stretch", r"(?:stretch|stretch out|do a stretch|stretch your (?:arms|body|back|legs)|limber up|loosen up|warm up)"),
    ("look_around", r"(?:look around|look about|glance around|look around the room|look left and right|scan the room|"
                    r"look around you|take a look around|survey the room|check your surroundings|look back)"),
    ("squat", r"(?:squat|squat down|crouch|crouch down|do a squat|kneel|kneel down|duck|hunker down|bend your knees)"),
    ("idle", r"(?:wait|stay|pause|stand still|stay still|hold still|do nothing|rest|relax|wait a (?:moment|bit|second|while))"),
]


def _template_pattern(form: str) -> str:
    """A corpus sentence form as a pattern: literal words escaped, "the {obj}" -> an optional determiner + slot."""
    parts = re.split(r"(\{obj\}|\{dest\})", form.lower())
    out = ""
    for part in parts:
        if part in ("{obj}", "{dest}"):
            out = re.sub(r"(?:the|a|an) $", "", out) + part
        else:
            out += re.escape(part).replace("\\ ", " ")
    return out


def _compile(pattern: str) -> re.Pattern:
    """``pattern`` with {obj} / {dest} as an optional determiner + a lazy named group, anchored."""
    rx = pattern.replace("{obj}", _DET + r"(?P<obj>.+?)").replace("{dest}", _DET + r"(?P<dest>.+?)")
    return re.compile(rx)


def _table() -> list[tuple[str, re.Pattern, bool]]:
    """(verb, compiled pattern, whether its literal words contain " and ") in priority order."""
    rows = [(verb, _compile(p), " and " in p) for verb, p in _PATTERNS]
    for key, forms in TEMPLATES.items():
        for form in forms:
            p = _template_pattern(form)
            rows.append((_TEMPLATE_VERB[key], _compile(p), " and " in form))
    return rows


_TABLE = _table()

_POLITE = re.compile(r"^(?:please |kindly |now |ok |okay |so |and |then |first |firstly |next |finally |lastly |"
                     r"afterwards |after that |also |could you |can you |would you |will you |i want you to |"
                     r"i would like you to |you should |go ahead and |try to |let's |lets )+")
_SPLIT = re.compile(r"\s*(?:[,;.]|\band then\b|\bthen\b|\bafter that\b|\bafterwards\b|\band\b)\s*")
_RELATION = re.compile(r"^(?P<head>.+?) " + _NEAR + r" " + _DET + r"(?P<near>.+)$")


def _clean(text: str) -> str:
    """Lower case, no determiner in front, single spaces, no trailing punctuation or "please"."""
    t = " ".join(str(text).lower().replace("’", "'").split()).strip(" .!?")
    t = re.sub(r" please$", "", t)
    t = re.sub(r"^" + _DET, "", t)
    return t.strip()


def parse_ref(phrase: str) -> Ref:
    """"chair by the desk" -> Ref("chair", near="desk"); "it" -> Ref("it")."""
    p = _clean(phrase)
    p = re.sub(r"^(?:one|ones) ", "", p)
    m = _RELATION.match(p)
    if m and m.group("head") not in PRONOUNS + PLACE_PRONOUNS:
        return Ref(_clean(m.group("head")), _clean(m.group("near")))
    return Ref(p)


#: "go", "come and" ... in front of any verb ("go lie down on the bed"): tried when the clause matches nothing
_GO_ALONE = re.compile(r"(?:go|come)(?: over| back| on)?")
_GO = re.compile(r"^(?:go|come|walk|head|run|hurry)(?: over| back| on)?(?: and| to)? (?=\S)")


def match_clause(clause: str) -> Step | None:
    """The most specific pattern that matches ``clause`` in full, as a step (None if none does)."""
    step = _match(clause)
    if step is None and _GO.match(clause):
        step = _match(_GO.sub("", clause, count=1))
        step = None if step is None else Step(step.verb, step.obj, step.dest, clause)
    return step


def _match(clause: str) -> Step | None:
    best, best_score = None, -1
    for verb, rx, _ in _TABLE:
        m = rx.fullmatch(clause)
        if m is None:
            continue
        slots = {k: v for k, v in m.groupdict().items() if v}
        score = len(clause) - sum(len(v) for v in slots.values())
        if score > best_score:
            best_score = score
            best = Step(verb, parse_ref(slots["obj"]) if "obj" in slots else None,
                        parse_ref(slots["dest"]) if "dest" in slots else None, clause)
    return best


def _compound(clause: str) -> bool:
    return any(c and rx.fullmatch(clause) for _, rx, c in _TABLE)


def split_clauses(instruction: str) -> list[str]:
    """Clauses of ``instruction`` (lower case, politeness removed), joined back where two of them
    form one sentence with "and" in the pattern table."""
    text = " ".join(instruction.lower().replace("’", "'").split())
    pieces = [p for p in _SPLIT.split(text) if p.strip()]
    out: list[str] = []
    i = 0
    while i < len(pieces):
        cur = _POLITE.sub("", pieces[i].strip()).strip()
        if i + 1 < len(pieces):
            joined = f"{cur} and {_POLITE.sub('', pieces[i + 1].strip()).strip()}"
            if _compound(joined) or (_GO_ALONE.fullmatch(cur) and match_clause(joined) is not None):
                cur, i = joined, i + 1  # "go and lie on the bed" is one step, not a stroll and then lying
        cur = re.sub(r" please$", "", cur).strip(" .!?")
        if cur:
            out.append(cur)
        i += 1
    return out


class RuleDecomposer:
    """The default :class:`Decomposer`: clause splitting plus the pattern table."""

    def decompose(self, instruction: str) -> list[Step]:
        clauses = split_clauses(instruction)
        if not clauses:
            raise UserError("the instruction is empty; say what to do, e.g. 'walk to the sofa and sit down'")
        steps = []
        for clause in clauses:
            step = match_clause(clause)
            if step is None:
                raise UserError(f"cannot understand {clause!r} in {instruction!r}; say e.g. 'walk to the table', "
                                "'sit on the sofa', 'pick up the cup', 'put it on the shelf', 'drink from the cup', "
                                "'wave'")
            steps.append(step)
        return steps


def decompose(instruction: str) -> list[Step]:
    """:meth:`RuleDecomposer.decompose`."""
    return RuleDecomposer().decompose(instruction)
