"""Phrases -> scene bodies: category names, synonyms and sentence-embedding similarity.

Each category present in the scene has labels: its synonyms (``vocabulary.texts.SYNONYMS``, the
first one the plain name) and its own name with spaces. A phrase p scores a category c by

    s(p, c) = 1.0 when p is c's plain name, 0.98 when p is another of its labels, else
    s(p, c) = min(0.97, max(contained(p, c), max_label cos(e(p), e(label))))

with e the sentence embedding (MiniLM, unit vectors, so the dot product is the cosine) and
contained = 0.85 + 0.1 |label| / |p| when a label occurs in p as whole words ("the big sofa").
An exact word thus beats any likeness ("mug" is the mug, not the cup whose synonym it also is).
Categories scoring at least ``threshold`` and within ``MARGIN`` of the best are candidates.
With a qualifier ("the chair by the desk") the candidate whose centre is nearest the
footprint of any object the qualifier names wins (chairs and office chairs alike); without
one, exact plain names first ("chair": the chairs before the office chairs), then the one
nearest the character (distance to its footprint; to the centre for a dynamic object).
``THRESHOLD`` was calibrated on MiniLM (tests/test_planner.py): unrelated words score <= 0.59 against the
library's labels ("piano" vs keyboard 0.59, "car" vs toy 0.56), paraphrases >= 0.64
("recliner" vs chair 0.64, "teacup" vs cup 0.66, "bookcase" vs bookshelf 0.71).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable

import numpy as np

from hsi_sim.errors import UserError
from hsi_sim.scene import Scene
from hsi_sim.scene.loader import SceneObject
from hsi_sim.vocabulary.texts import SYNONYMS

THRESHOLD = 0.62
MARGIN = 0.03
#: how many object names an error message lists before "…"
LIST_NAMES = 12


def labels(category: str) -> tuple[str, ...]:
    """Words for ``category``: its synonyms (plain name first), then the name with spaces."""
    out = [s.lower() for s in SYNONYMS.get(category, ())]
    plain = category.replace("_", " ").lower()
    if plain not in out:
        out.append(plain)
    return tuple(out)


def word(category: str) -> str:
    """The plain word for a category (the first synonym): what texts are filled with."""
    return SYNONYMS.get(category, (category.replace("_", " "),))[0]


def object_list(scene: Scene, names: Iterable[str] | None = None) -> str:
    """"sofa_0, coffee_table_0, … " — up to LIST_NAMES names, then "…"."""
    names = list(scene.index.objects if names is None else names)
    text = ", ".join(names[:LIST_NAMES])
    return text + " …" if len(names) > LIST_NAMES else text


def exact(phrase: str, category: str) -> float:
    """1.0 when ``phrase`` is the category's plain name, 0.98 when another of its labels, else 0."""
    words = labels(category)
    return 1.0 if phrase == words[0] else 0.98 if phrase in words else 0.0


def contained(phrase: str, category: str) -> float:
    """0.85 + 0.1 |label| / |phrase| for the longest label found in ``phrase`` as whole words, else 0."""
    best = 0.0
    for label in labels(category):
        if re.search(r"(?:^|\s)" + re.escape(label) + r"(?:\s|$)", phrase):
            best = max(best, 0.85 + 0.1 * len(label) / len(phrase))
    return best


def footprint_distance(xy: np.ndarray, aabb: np.ndarray) -> np.ndarray | float:
    """Distance (m) from points (..., 2) to the x-y rectangle of an AABB (2, 3); 0 inside."""
    d = np.maximum(np.maximum(aabb[0, :2] - np.asarray(xy), np.asarray(xy) - aabb[1, :2]), 0.0)
    out = np.linalg.norm(d, axis=-1)
    return float(out) if np.ndim(out) == 0 else out


class Grounder:
    """Finds the scene objects a phrase means (see the module docstring for the scores).

    ``encoder``: an object with ``encode(list[str]) -> (n, d)`` unit vectors, or None for
    ``hsi_sim.model.text.text_encoder("minilm")`` (loaded on first use)."""

    def __init__(self, scene: Scene, encoder=None, threshold: float = THRESHOLD) -> None:
        self.scene = scene
        self.threshold = threshold
        self._encoder = encoder
        self._label_rows: list[tuple[str, str]] = [(c, lab) for c in scene.index.categories for lab in labels(c)]
        self._label_emb: np.ndarray | None = None

    @property
    def encoder(self):
        if self._encoder is None:
            from hsi_sim.model.text import text_encoder

            self._encoder = text_encoder("minilm")
        return self._encoder

    def category_scores(self, phrase: str) -> dict[str, float]:
        """s(phrase, c) for every category c in the scene."""
        phrase = " ".join(phrase.lower().split())
        if self._label_emb is None:
            self._label_emb = np.asarray(self.encoder.encode([lab for _, lab in self._label_rows]), np.float64)
        sims = self._label_emb @ np.asarray(self.encoder.encode([phrase])[0], np.float64)
        out: dict[str, float] = {}
        for (cat, _), s in zip(self._label_rows, sims):
            out[cat] = max(out.get(cat, 0.0), float(s))
        for cat in out:
            out[cat] = exact(phrase, cat) or min(0.97, max(out[cat], contained(phrase, cat)))
        return out

    def matches(self, phrase: str, allowed: Callable[[SceneObject], bool] | None = None) -> list[str]:
        """Names of the objects ``phrase`` may mean (categories within MARGIN of the best score and
        at least ``threshold``), among those ``allowed`` accepts, best score first; [] when none."""
        return list(self.scored(phrase, allowed))

    def scored(self, phrase: str, allowed: Callable[[SceneObject], bool] | None = None) -> dict[str, float]:
        """:meth:`matches` with each object's category score."""
        if phrase in self.scene.index.objects:  # a body name said outright
            o = self.scene.index.objects[phrase]
            return {phrase: 1.0} if allowed is None or allowed(o) else {}
        scores = self.category_scores(phrase)
        ok = {c: s for c, s in scores.items() if s >= self.threshold
              and any(allowed is None or allowed(self.scene.index.objects[n]) for n in self.scene.index.categories[c])}
        if not ok:
            return {}
        top = max(ok.values())
        cats = sorted((c for c, s in ok.items() if s >= top - MARGIN), key=lambda c: -ok[c])
        return {n: ok[c] for c in cats for n in self.scene.index.categories[c]
                if allowed is None or allowed(self.scene.index.objects[n])}

    def ground(self, phrase: str, near: str | None, at_xy: np.ndarray,
               allowed: Callable[[SceneObject], bool] | None = None, what: str = "",
               centre: Callable[[str], np.ndarray] | None = None) -> str:
        """The one object ``phrase`` means: among :meth:`matches`, the one whose centre is nearest
        the footprint of any object ``near`` means, else (plain names first) the one nearest the
        character at ``at_xy`` (2,).

        ``what`` ("sit on") words the error when the phrase names only objects ``allowed``
        rejects; ``centre(name)`` gives an object's current x-y (defaults to its AABB centre at
        load). UserError "no object like 'piano' in living_room_01; objects: …" when nothing matches."""
        scores = self.scored(phrase, allowed)
        names = list(scores)
        if not names:
            everything = self.matches(phrase)
            if everything and allowed is not None:
                able = [o.name for o in self.scene.index.objects.values() if allowed(o)]
                raise UserError(f"cannot {what or 'use'} the {phrase} ({', '.join(everything[:3])}"
                                f"{' …' if len(everything) > 3 else ''}) in {self.scene.name}; objects to "
                                f"{what or 'use'}: {object_list(self.scene, able) or 'none'}")
            raise UserError(f"no object like {phrase!r} in {self.scene.name}; objects: {object_list(self.scene)}")
        centre = centre or (lambda n: self.scene.index.objects[n].aabb.mean(axis=0)[:2])
        at_xy = np.asarray(at_xy, np.float64)[:2]
        if near is not None:
            refs = [n for n in self.matches(near) if n not in names] or self.matches(near)
            if not refs:
                raise UserError(f"no object like {near!r} in {self.scene.name}; objects: {object_list(self.scene)}")
            objs = self.scene.index.objects

            def qualifier(n: str) -> float:
                return min((footprint_distance(centre(n), objs[r].aabb) for r in refs if r != n), default=np.inf)

            key = {n: (round(qualifier(n), 2), 0.0, self._distance(n, at_xy, centre)) for n in names}
        else:
            key = {n: (0.0, -float(scores[n] >= 1.0), self._distance(n, at_xy, centre)) for n in names}
        return min(names, key=lambda n: key[n])

    def _distance(self, name: str, at_xy: np.ndarray, centre: Callable[[str], np.ndarray]) -> float:
        o = self.scene.index.objects[name]
        if o.dynamic:
            return float(np.linalg.norm(centre(name) - at_xy))
        return float(footprint_distance(at_xy, o.aabb))
