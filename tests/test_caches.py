"""The disk caches (issue 13, "time to result"): text embeddings and the scene's signed distance
field. Each: a warm entry is used (the expensive path is not taken), a changed key never reuses
a stale entry, a corrupt or foreign file is rebuilt (not trusted, not a crash), and concurrent
writers of one entry leave a whole file."""

import threading

import numpy as np
import pytest

from hsi_sim import cache
from hsi_sim.model.text import MiniLMEncoder, TextEncoder
from hsi_sim.scene.occupancy import OccupancyGrid


@pytest.fixture(autouse=True)
def cache_root(tmp_path, monkeypatch):
    monkeypatch.setenv("HSI_SIM_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


# -- the helpers -------------------------------------------------------------------------------------
def test_digest_separates_parts():
    assert cache.digest("ab", "c") != cache.digest("a", "bc")
    assert cache.digest(np.zeros(3, np.float32)) != cache.digest(np.zeros(3, np.float64))
    assert len(cache.digest("x", length=24)) == 24


@pytest.mark.parametrize("suffix", [".npy", ".npz"])
def test_round_trip_and_unusable_files(cache_root, suffix):
    path = cache.entry("kind", "key", suffix)
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    assert cache.load_array(path) is None  # missing
    assert cache.save_array(path, a) == path and path.parent == cache_root / "kind"
    assert np.array_equal(cache.load_array(path, (3, 4), np.float32), a)
    assert cache.load_array(path, (4, 3), np.float32) is None  # foreign shape
    assert cache.load_array(path, (3, 4), np.float64) is None  # foreign dtype
    path.write_bytes(path.read_bytes()[:40])  # truncated
    assert cache.load_array(path) is None
    path.write_bytes(b"garbage")
    assert cache.load_array(path) is None
    cache.save_array(path, np.full(3, np.nan, np.float32))
    assert cache.load_array(path) is None  # non-finite
    assert not [p for p in path.parent.iterdir() if "partial" in p.name]


def test_a_refused_write_is_skipped(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cache.save_array(blocker / "sub" / "x.npy", np.zeros(2)) is None


def test_concurrent_writers_leave_a_whole_file(cache_root):
    path = cache.entry("race", "same", ".npz")
    arrays = [np.full((64, 64), k, np.float32) for k in range(2)]
    seen, errors = [], []

    def write(a):
        try:
            for _ in range(40):
                cache.save_array(path, a)
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    def read():
        for _ in range(200):
            got = cache.load_array(path, (64, 64), np.float32)
            if got is not None:
                seen.append(float(got[0, 0]) if np.all(got == got[0, 0]) else None)

    threads = [threading.Thread(target=write, args=(a,)) for a in arrays] + [threading.Thread(target=read)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and None not in seen  # every read saw one writer's whole array
    assert float(cache.load_array(path)[0, 0]) in (0.0, 1.0)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left


# -- text embeddings ---------------------------------------------------------------------------------
class Counting(TextEncoder):
    """A deterministic fake encoder that counts its calls; ``key`` is its cache key."""

    name, dim = "counting", 8

    def __init__(self, key="k1"):
        super().__init__()
        self.key, self.calls = key, []

    def cache_key(self):
        return self.key

    def _encode(self, texts):
        self.calls.append(list(texts))
        seed = [sum(map(ord, t)) + len(self.key) for t in texts]
        return np.stack([np.random.default_rng(s).standard_normal(self.dim) for s in seed]).astype(np.float32)


def test_text_cache_is_used_by_a_new_encoder():
    first = Counting()
    e = first.encode(["sit on the sofa", "pick up the cup", "sit on the sofa"])
    assert sorted(first.calls) == [["pick up the cup"], ["sit on the sofa"]]  # one text at a time
    second = Counting()  # as a new process would: empty memory cache
    assert np.array_equal(second.encode(["pick up the cup", "sit on the sofa", "sit on the sofa"]), e[[1, 0, 2]])
    assert second.calls == []
    second.encode(["walk to the bed"])
    assert second.calls == [["walk to the bed"]]


def test_text_cache_stale_key_is_not_reused():
    Counting("k1").encode(["sit on the sofa"])
    other = Counting("k2")  # another model (weights, library versions)
    e = other.encode(["sit on the sofa"])
    assert other.calls == [["sit on the sofa"]]
    assert np.array_equal(e[0], other._encode(["sit on the sofa"])[0])


def test_text_cache_corrupt_entry_is_rebuilt(cache_root):
    good = Counting().encode(["sit on the sofa"])
    (entry,) = (cache_root / "text" / "k1").iterdir()
    entry.write_bytes(b"\x93NUMPY garbage")
    again = Counting()
    assert np.array_equal(again.encode(["sit on the sofa"]), good) and len(again.calls) == 1
    assert np.array_equal(cache.load_array(entry, (8,), np.float32), good[0])  # rewritten


def test_an_unwritable_cache_only_costs_time(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("HSI_SIM_CACHE", str(blocker / "cache"))  # cannot be created
    e = Counting().encode(["sit on the sofa"])
    again = Counting()
    assert np.array_equal(again.encode(["sit on the sofa"]), e) and again.calls == [["sit on the sofa"]]
    assert np.array_equal(_grid().sdf(0.1), _grid().sdf(0.1, cache=False))


def test_no_cache_key_means_memory_only(cache_root):
    class Plain(Counting):
        def cache_key(self):
            return None

    enc = Plain()
    enc.encode(["a", "b"])
    assert enc.calls == [["a", "b"]]  # batched, as before
    assert not (cache_root / "text").exists()


def test_minilm_key_follows_its_files(tmp_path):
    enc = MiniLMEncoder()
    assert enc._model is None  # nothing loaded yet
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "model.safetensors").write_bytes(b"weights")
    enc.folder = folder
    k1 = enc.cache_key()
    enc._key = None
    assert enc.cache_key() == k1  # stable
    (folder / "model.safetensors").write_bytes(b"other weights")
    enc._key = None
    assert enc.cache_key() != k1  # changed weights: a new key
    assert MiniLMEncoder(disk_cache=False).cache_key() is None


def test_minilm_warm_encoder_does_not_load_the_weights():
    texts = ["pick up the cup and sit on the sofa", "sofa"]
    cold = MiniLMEncoder()
    e = cold.encode(texts)
    assert cold._model is not None
    single = np.stack([cold.model.encode([t], convert_to_numpy=True, normalize_embeddings=True,
                                         show_progress_bar=False)[0] for t in texts])
    assert np.array_equal(e, single)  # each text encoded on its own: independent of the batch
    warm = MiniLMEncoder()
    assert np.array_equal(warm.encode(texts), e) and warm._model is None


# -- the signed distance field -----------------------------------------------------------------------
def _grid(shift=0):
    occ = np.zeros((40, 30, 20), bool)
    occ[10 + shift: 18 + shift, 8:20, 0:9] = True
    occ[28:33, 2:6, 5:15] = True
    return OccupancyGrid(occ, np.array([-0.4, -0.3, 0.0]), 0.02)


def _no_compute(*_):
    raise AssertionError("the field was computed, not read from the cache")


def test_sdf_cache_warm_entry_equals_the_computed_field(monkeypatch, cache_root):
    field = _grid().sdf(0.1)
    assert np.array_equal(field, _grid().sdf(0.1, cache=False))
    assert len(list((cache_root / "sdf").iterdir())) == 1
    monkeypatch.setattr(OccupancyGrid, "_compute_sdf", _no_compute)
    warm = _grid()
    assert np.array_equal(warm.sdf(0.1), field) and warm.sdf(0.1).dtype == np.float32


def test_sdf_cache_stale_key_is_not_reused(cache_root):
    a = _grid().sdf(0.1)
    moved = _grid(shift=2)  # one piece of furniture moved: other bits, another key
    assert not np.array_equal(moved.sdf(0.1), a)
    assert np.array_equal(moved.sdf(0.1), _grid(shift=2).sdf(0.1, cache=False))
    other_truncation = _grid().sdf(0.2)
    assert np.array_equal(other_truncation, _grid().sdf(0.2, cache=False))
    coarse = OccupancyGrid(_grid().occupied, np.zeros(3), 0.04)  # same bits, other voxel size
    assert np.array_equal(coarse.sdf(0.1), coarse.sdf(0.1, cache=False)) and not np.array_equal(coarse.sdf(0.1), a)
    assert len(list((cache_root / "sdf").iterdir())) == 4


@pytest.mark.parametrize("damage", [b"garbage", b"", "truncate", "foreign"])
def test_sdf_cache_corrupt_entry_is_rebuilt(cache_root, damage):
    field = _grid().sdf(0.1)
    (entry,) = (cache_root / "sdf").iterdir()
    if damage == "truncate":
        entry.write_bytes(entry.read_bytes()[:100])
    elif damage == "foreign":
        cache.save_array(entry, np.zeros((3, 3), np.float32))
    else:
        entry.write_bytes(damage)
    assert np.array_equal(_grid().sdf(0.1), field)
    assert np.array_equal(cache.load_array(entry, field.shape, np.float32), field)  # rewritten whole
