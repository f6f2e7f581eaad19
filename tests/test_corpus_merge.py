import json

import numpy as np
import pytest

from hsi_sim.corpus.format import Corpus, Segment, Sequence
from hsi_sim.corpus.merge import merge_corpora
from hsi_sim.errors import UserError


def _corpus(seed: int, lengths: list[int], meta: dict) -> Corpus:
    """A tiny corpus as test_corpus_format builds one: sequences of random joints (the first with a
    moved object), two segments per sequence."""
    rng = np.random.default_rng(seed)
    seqs, segs = [], []
    for i, n in enumerate(lengths):
        objects = ["cup_1"] if i == 0 else []
        seqs.append(Sequence(f"room_{i:05d}", "living_room_01", rng.random((n, 28, 3)), objects,
                             rng.random((n, 1, 7)) if objects else None, f"seed {seed}, sequence {i}"))
        segs.append(Segment(i, 0, n // 2, "locomotion", "walk", ["walk to the sofa"], key_frame=n // 2 - 1,
                            pelvis_goal=[1.0, float(i)]))
        segs.append(Segment(i, n // 2, n, "scene_interaction", "sit_down", ["sit on the sofa"], key_frame=n - 3,
                            object="sofa_0"))
    return Corpus(seqs, segs, meta)


def test_merge_concatenates_sequences_segments_and_arrays(tmp_path):
    a = _corpus(0, [40, 30], {"split": "train", "seed": 0, "licence": "CC BY-NC 4.0 (A)"})
    b = _corpus(1, [25, 50, 35], {"split": "train", "seed": 11, "focus": ["sit_down"], "licence": "CC BY-NC 4.0 (B)"})
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    merge_corpora([tmp_path / "a", tmp_path / "b"], tmp_path / "ab")
    m = Corpus.load(tmp_path / "ab")
    assert len(m.sequences) == 5 and len(m.segments) == len(a.segments) + len(b.segments) == 10
    assert [s.frames for s in m.sequences] == [40, 30, 25, 50, 35]
    # names stay unique: a name taken by part 1 gets the part's folder appended
    assert len({s.name for s in m.sequences}) == 5 and m.sequences[2].name == "room_00000@b"
    # segment k of part 2 points at the same frames it did in part 2
    b_back = Corpus.load(tmp_path / "b")
    for k, seg in enumerate(b_back.segments):
        got = m.segments[len(a.segments) + k]
        assert got.sequence == seg.sequence + 2 and (got.start, got.end, got.motion_type) == (seg.start, seg.end, seg.motion_type)
        np.testing.assert_array_equal(m.sequences[got.sequence].joints[got.start: got.end],
                                      b_back.sequences[seg.sequence].joints[seg.start: seg.end])
    np.testing.assert_array_equal(m.sequences[2].joints, b_back.sequences[0].joints)
    np.testing.assert_array_equal(m.sequences[2].object_pose, b_back.sequences[0].object_pose)
    assert m.sequences[3].object_pose is None
    assert m.meta["split"] == "train" and m.meta["licence"] == "CC BY-NC 4.0 (A); CC BY-NC 4.0 (B)"
    parts = m.meta["parts"]
    assert [p["folder"] for p in parts] == [str(tmp_path / "a"), str(tmp_path / "b")]
    assert [(p["sequences"], p["segments"], p["first_sequence"]) for p in parts] == [(2, 4, 0), (3, 6, 2)]
    assert parts[1]["focus"] == ["sit_down"] and parts[0]["licence"] == "CC BY-NC 4.0 (A)"
    assert not list((tmp_path / "ab").glob(".*partial*"))


def test_merge_cuts_each_sequence_before_what_an_older_synthesizer_made_wrong(tmp_path):
    """``cut_before="sit_down@sofa"``: a sequence ends where its first sofa sit starts (that segment
    and the later ones go, its objects' poses cut alike); one on a chair keeps all; one cut shorter
    than MIN_FRAMES goes; the meta counts it."""
    a = _corpus(0, [200, 90, 300], {"split": "train", "seed": 0})
    a.segments[3].object = "chair_2"  # sequence 1 sits on a chair
    a.save(tmp_path / "a")
    b = _corpus(1, [100], {"split": "train", "seed": 1})  # its cut leaves 50 frames < MIN_FRAMES
    b.save(tmp_path / "b")
    m = merge_corpora([tmp_path / "a", tmp_path / "b"], tmp_path / "ab", cut_before="sit_down@sofa")
    assert [s.frames for s in m.sequences] == [100, 90, 150]
    assert [(g.sequence, g.motion_type) for g in m.segments] == [(0, "walk"), (1, "walk"), (1, "sit_down"), (2, "walk")]
    assert m.sequences[0].object_pose.shape == (100, 1, 7)
    np.testing.assert_array_equal(Corpus.load(tmp_path / "ab").sequences[2].joints, a.sequences[2].joints[:150])
    assert m.meta["parts"][0]["cut"] == {"cut_before": "sit_down@sofa", "sequences_cut": 2, "sequences_dropped": 0,
                                         "segments_dropped": 2}
    assert m.meta["parts"][1]["cut"]["sequences_dropped"] == 1
    with pytest.raises(UserError, match="names no motion type"):
        merge_corpora([tmp_path / "a", tmp_path / "b"], tmp_path / "x", cut_before="@sofa")


def test_merge_refuses_missing_and_mismatched_corpora(tmp_path):
    _corpus(0, [20], {}).save(tmp_path / "a")
    _corpus(1, [20], {}).save(tmp_path / "b")
    with pytest.raises(UserError, match="no corpus folder .*nowhere"):
        merge_corpora([tmp_path / "a", tmp_path / "nowhere"], tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="is not a corpus"):
        merge_corpora([tmp_path / "a", tmp_path / "empty"], tmp_path / "out")
    with pytest.raises(UserError, match="two or more"):
        merge_corpora([tmp_path / "a"], tmp_path / "out")
    with pytest.raises(UserError, match="one of the corpora merged"):
        merge_corpora([tmp_path / "a", tmp_path / "b"], tmp_path / "a")
    index = json.loads((tmp_path / "b" / "index.json").read_text())
    (tmp_path / "b" / "index.json").write_text(json.dumps({**index, "fps": 25.0}))
    with pytest.raises(UserError, match="25.0 fps, corpora here are 30 fps"):
        merge_corpora([tmp_path / "a", tmp_path / "b"], tmp_path / "out")
    (tmp_path / "b" / "index.json").write_text(json.dumps({**index, "format_version": 0}))
    with pytest.raises(UserError, match="corpus format 0, this version reads 1"):
        merge_corpora([tmp_path / "a", tmp_path / "b"], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_merge_command_line(tmp_path, capsys):
    from hsi_sim.cli.main import main

    _corpus(0, [20, 30], {"split": "train"}).save(tmp_path / "a")
    _corpus(1, [40], {"split": "train"}).save(tmp_path / "b")
    assert main(["corpus", "merge", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "ab")]) == 0
    out = capsys.readouterr().out
    assert "3 sequences" in out and "6 segments" in out
    assert len(Corpus.load(tmp_path / "ab").sequences) == 3
    assert main(["corpus", "merge", str(tmp_path / "a"), str(tmp_path / "missing"), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing" in err
