import numpy as np
import pytest

from hsi_sim.corpus.format import Corpus, Segment, Sequence
from hsi_sim.vocabulary.texts import TEMPLATES, phrasings, sample_texts


def _corpus():
    rng = np.random.default_rng(0)
    seqs = [Sequence("a", "living_room_01", rng.random((50, 28, 3)), ["cup_1"], rng.random((50, 1, 7))),
            Sequence("b", "kitchen_01", rng.random((40, 28, 3)), ["cup_1", "bowl_2"], rng.random((40, 2, 7))),
            Sequence("c", "office_01", rng.random((30, 28, 3)))]
    segs = [Segment(0, 0, 20, "locomotion", "walk", ["walk to the sofa", "go to the couch"], key_frame=18,
                    pelvis_goal=[1.0, 2.0]),
            Segment(1, 5, 30, "reach", "pick_up", ["pick up the cup"], right_hand=20, object="cup_1",
                    hand_goal=[0.5, 0.2, 0.8], need_scene=False),
            Segment(2, 0, 30, "hand_held", "wave", ["wave"])]
    return Corpus(seqs, segs, {"split": "train"})


def test_round_trip(tmp_path):
    c = _corpus()
    back = Corpus.load(c.save(tmp_path / "corpus"))
    assert [s.name for s in back.sequences] == ["a", "b", "c"]
    for a, b in zip(c.sequences, back.sequences):
        np.testing.assert_allclose(a.joints, b.joints, atol=1e-6)
        if a.object_names:
            np.testing.assert_allclose(a.object_pose, b.object_pose, atol=1e-6)
        else:
            assert b.object_pose is None
    assert back.segments == c.segments and back.meta == {"split": "train"}
    assert back.segments[0].end_range == 19 and back.segments[1].need_scene is False
    assert not list((tmp_path / "corpus").glob(".*partial*"))


def test_bad_segments_and_files(tmp_path):
    with pytest.raises(ValueError, match="stage"):
        Segment(0, 0, 10, "dance", "x", ["t"])
    with pytest.raises(ValueError, match="start < end"):
        Segment(0, 5, 5, "reach", "x", ["t"])
    with pytest.raises(ValueError, match="text"):
        Segment(0, 0, 5, "reach", "x", [""])
    with pytest.raises(ValueError, match="right_hand 9 lies outside"):
        Segment(0, 0, 5, "reach", "x", ["t"], right_hand=9)
    c = _corpus()
    c.segments.append(Segment(7, 0, 5, "reach", "x", ["t"]))
    with pytest.raises(ValueError, match="sequence 7"):
        c.validate()
    with pytest.raises(FileNotFoundError, match="not a corpus"):
        Corpus.load(tmp_path)
    with pytest.raises(ValueError, match="NaN"):
        Sequence("n", "s", np.full((3, 28, 3), np.nan))


def test_texts_have_paraphrases_and_held_out_forms():
    for motion in TEMPLATES:
        train, held = phrasings(motion, "sofa", "table"), phrasings(motion, "sofa", "table", split="heldout")
        assert train and held and not set(train) & set(held)
    assert "sit on the couch" in phrasings("sit_down", "sofa")
    texts = sample_texts("pick_up", np.random.default_rng(1), "cup", count=3)
    assert len(set(texts)) == 3 and all("cup" in t or "mug" in t for t in texts)
    with pytest.raises(ValueError, match="no texts for motion type 'fly'"):
        phrasings("fly")


def test_older_format_is_refused_with_the_fix(tmp_path):
    import json

    folder = _corpus().save(tmp_path / "c")
    index = json.loads((folder / "index.json").read_text())
    index["format_version"] = 0
    (folder / "index.json").write_text(json.dumps(index))
    with pytest.raises(ValueError, match="format 0.*rebuild it with hsi-sim corpus build"):
        Corpus.load(folder)
