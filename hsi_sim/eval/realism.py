"""Table 3, interaction realism: a text–motion feature evaluator and the metrics of Guo et al. 2022.

Clips: every interaction segment (not locomotion) of a corpus long enough for ``CLIP_WINDOWS``
model windows at 10 fps (2 history frames + 14 per window: 30 frames, 3 s), from the segment's
start (or, with ``clip_every_s``, from every ``clip_every_s`` seconds inside it, so that the clips
cover the whole of each action's progress, as the evaluator's own training clips do); a clip is
canonicalized by its first 2 frames (``skeleton.canonical_transform``).
- **Real** clips are the data; **generated** clips start from the data's 2 history frames and
  the model writes the rest window after window with the data's conditions (the segment's first
  text with its progress number, its goals, the dual voxels at the generated pose with the data's
  object poses), as ``train.preview`` does, batched, without any guide.
- **The evaluator** (:class:`FeatureEvaluator`): a 1-D convolutional motion encoder over per-frame
  positions and velocities and an MLP over the MiniLM text embedding, both to ``FEATURE_DIM``
  unit vectors, trained contrastively (symmetric InfoNCE, temperature ``TAU``; items of the same
  text are not negatives of each other) on the *train* corpus's real clips (starts every 0.5 s
  inside each segment, any of its paraphrases; two items are not negatives of each other when
  they share the segment's text or the sampled paraphrase). Cached under ``<cache>/evaluator/<key>``
  (safetensors + JSON; key: the train corpus's files and the evaluator's settings).
- **Metrics** on the features: FID between real and generated clips; Diversity = mean distance of
  ``DIVERSITY_PAIRS`` random pairs of distinct clips; MultiModality = mean distance over all pairs
  of ``MM_SAMPLES`` samples of the same clip (``MM_CLIPS`` clips; Guo et al. draw 10 pairs per
  text instead); R-precision top-1/2/3 = how often a clip's own text is
  among the nearest 1/2/3 of itself and 31 texts of other clips (the expectation over those pools,
  exactly: :func:`r_precision`). Each figure is the mean ±
  1.96σ/√reps over ``reps`` generations with different seeds. The real row's FID compares two
  random halves of the real clips (the sampling floor, of half as many clips per side as the
  other rows, so a little higher than theirs would be).
- **Paired differences** (:func:`paired`): every row generates with the same seeds (1000 r + 1)
  from the same starts, so row A against row B is judged
  on d_r = metric_A(r) − metric_B(r), mean ± 1.96σ/√reps; A is *better* when the whole interval
  is on its side (FID lower, top-3 higher). The real clips are the same for every row: their own
  sampling noise is not in these intervals.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch
from scipy import linalg
from torch import nn
from tqdm import tqdm

from hsi_sim import skeleton as sk

CLIP_WINDOWS = 2
FEATURE_DIM = 64
TAU = 0.07
TRAIN_STEPS, BATCH = 1500, 256
DIVERSITY_PAIRS, MM_CLIPS, MM_SAMPLES, R_POOL = 300, 30, 10, 32
EVALUATOR_VERSION = 2


# -- clips ---------------------------------------------------------------------------------------
def clip_starts(corpus, spec, windows: int = CLIP_WINDOWS, every: int | None = None) -> list[tuple[int, int, int]]:
    """(sequence, segment, start source frame) of every interaction segment long enough for
    ``windows`` windows; more starts every ``every`` source frames inside it when given."""
    need = (spec.history + (spec.frames - spec.history) * windows - 1) * spec.step + 1
    out = []
    for k, seg in enumerate(corpus.segments):
        if seg.stage == "locomotion":
            continue
        last = min(seg.end, corpus.sequences[seg.sequence].frames) - need
        starts = range(seg.start, last + 1, every) if every else ([seg.start] if last >= seg.start else [])
        out += [(seg.sequence, k, s) for s in starts]
    return out


def real_clips(corpus, spec, starts: list[tuple[int, int, int]], windows: int = CLIP_WINDOWS) -> np.ndarray:
    """World joints (N, T, 28, 3) at the model's fps of the clips ``starts``."""
    t = spec.history + (spec.frames - spec.history) * windows
    return np.stack([corpus.sequences[s].joints[f + spec.step * np.arange(t)] for s, _, f in starts]).astype(np.float64)


def canonical(clips: np.ndarray, history: int = 2) -> np.ndarray:
    """Clips (N, T, 28, 3) in the canonical frame of their first ``history`` frames."""
    origin, yaw = sk.canonical_transform(clips[:, :history])
    return sk.to_frame(clips, origin, yaw).astype(np.float32)


@torch.no_grad()
def generate(generator, ds, starts: list[tuple[int, int, int]], text_embeddings: np.ndarray, seed: int,
             windows: int = CLIP_WINDOWS, batch: int = 128) -> np.ndarray:
    """Generated world clips (N, T, 28, 3): the data's history, then ``windows`` model windows."""
    from hsi_sim.train.preview import data_conditions

    spec = ds.spec
    gen_frames = spec.frames - spec.history
    g = torch.Generator().manual_seed(seed)
    out = []
    for a in range(0, len(starts), batch):
        part = starts[a: a + batch]
        sample = [np.stack([ds.corpus.sequences[s].joints[f + spec.step * np.arange(spec.history)] for s, _, f in part])]
        for w in range(windows):
            hist = np.concatenate(sample, axis=1)[:, -spec.history:].astype(np.float64)
            origin, yaw = sk.canonical_transform(hist)
            conds = []
            for i, (s, k, f) in enumerate(part):
                seg = ds.corpus.segments[k]
                frame = f + w * gen_frames * spec.step
                conds.append(data_conditions(ds, s, seg, frame, origin[i], float(yaw[i]), text_embeddings[a + i],
                                             frame + spec.first_generated - seg.start))
            cond = {key: torch.cat([c[key] for c in conds]) for key in conds[0]}
            window = generator.sample(sk.to_frame(hist, origin, yaw), cond, g)
            sample.append(sk.from_frame(window.astype(np.float64), origin, yaw)[:, spec.history:])
        out.append(np.concatenate(sample, axis=1))
    return np.concatenate(out)


# -- the evaluator -------------------------------------------------------------------------------
def motion_features(canonical_clips: np.ndarray) -> np.ndarray:
    """Per-frame inputs (N, T, 168): positions (m) and velocities (m per frame) of the 28 joints."""
    x = np.asarray(canonical_clips, np.float32).reshape(len(canonical_clips), canonical_clips.shape[1], -1)
    v = np.diff(x, axis=1, prepend=x[:, :1])
    return np.concatenate([x, v], axis=2)


class FeatureEvaluator(nn.Module):
    """Motion (N, T, 168) -> unit features (N, D); text embedding (N, 384) -> unit features (N, D)."""

    def __init__(self, inputs: int = 168, text_dim: int = 384, width: int = 256, dim: int = FEATURE_DIM) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(inputs))
        self.register_buffer("std", torch.ones(inputs))
        self.motion = nn.Sequential(nn.Conv1d(inputs, width, 3, padding=1), nn.GELU(),
                                    nn.Conv1d(width, width, 3, stride=2, padding=1), nn.GELU(),
                                    nn.Conv1d(width, width, 3, stride=2, padding=1), nn.GELU())
        self.motion_head = nn.Linear(2 * width, dim)
        self.text = nn.Sequential(nn.Linear(text_dim, width), nn.GELU(), nn.Linear(width, dim))

    def encode_motion(self, feats: torch.Tensor) -> torch.Tensor:
        h = self.motion(((feats - self.mean) / self.std).transpose(1, 2))
        return nn.functional.normalize(self.motion_head(torch.cat([h.mean(2), h.amax(2)], 1)), dim=1)

    def encode_text(self, emb: torch.Tensor) -> torch.Tensor:
        return nn.functional.normalize(self.text(emb), dim=1)


def _corpus_key(folder: Path) -> str:
    h = hashlib.sha256(f"v{EVALUATOR_VERSION} {TRAIN_STEPS} {BATCH} {FEATURE_DIM} {TAU} {CLIP_WINDOWS}".encode())
    for name in ("index.json",):
        h.update((folder / name).read_bytes())
    return h.hexdigest()[:16]


def train_evaluator(train_corpus: str | os.PathLike, seed: int = 0, progress: bool = True) -> FeatureEvaluator:
    """The evaluator of ``train_corpus`` (trained once, then read from the cache)."""
    from safetensors.torch import load_file, save_file

    from hsi_sim.corpus.format import Corpus
    from hsi_sim.corpus.windows import WindowSpec
    from hsi_sim.model.text import text_encoder
    from hsi_sim.paths import cache_dir

    folder = Path(train_corpus)
    key = _corpus_key(folder)
    where = cache_dir() / "evaluator" / key
    net = FeatureEvaluator()
    if (where / "evaluator.safetensors").is_file():
        net.load_state_dict(load_file(where / "evaluator.safetensors"))
        return net.eval()
    corpus, spec = Corpus.load(folder), WindowSpec()
    starts = clip_starts(corpus, spec, every=15)
    feats = motion_features(canonical(real_clips(corpus, spec, starts)))
    texts = sorted({t for _, k, _ in starts for t in corpus.segments[k].texts})
    tid = {t: i for i, t in enumerate(texts)}
    emb = torch.from_numpy(text_encoder("minilm").encode(texts).astype(np.float32))
    options = [[tid[t] for t in corpus.segments[k].texts] for _, k, _ in starts]
    group = np.array([tid[corpus.segments[k].texts[0]] for _, k, _ in starts])
    x = torch.from_numpy(feats)
    net.mean.copy_(x.reshape(-1, x.shape[-1]).mean(0))
    net.std.copy_(x.reshape(-1, x.shape[-1]).std(0).clamp_min(1e-4))
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=1e-3, total_steps=TRAIN_STEPS)
    net.train()
    for _ in tqdm(range(TRAIN_STEPS), desc="feature evaluator", unit="step", disable=not progress):
        rows = rng.choice(len(starts), size=min(BATCH, len(starts)), replace=False)
        t = torch.tensor([options[r][rng.integers(len(options[r]))] for r in rows])
        m, e = net.encode_motion(x[rows]), net.encode_text(emb[t])
        logits = m @ e.T / TAU
        g = torch.from_numpy(group[rows])
        same = ((g[:, None] == g[None, :]) | (t[:, None] == t[None, :])) & ~torch.eye(len(rows), dtype=torch.bool)
        logits = logits.masked_fill(same, -1e4)  # the same text is not a negative
        target = torch.arange(len(rows))
        loss = 0.5 * (nn.functional.cross_entropy(logits, target) + nn.functional.cross_entropy(logits.T, target))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    net.eval()
    where.mkdir(parents=True, exist_ok=True)
    tmp = where / ".evaluator.partial.safetensors"
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, tmp)
    os.replace(tmp, where / "evaluator.safetensors")
    (where / "evaluator.json").write_text(json.dumps({"corpus": str(folder), "clips": len(starts), "texts": len(texts),
                                                      "steps": TRAIN_STEPS, "final_loss": float(loss.detach())}, indent=1))
    return net


# -- metrics -------------------------------------------------------------------------------------
def fid(a: np.ndarray, b: np.ndarray) -> float:
    """Fréchet distance of Gaussians fitted to features a (N, D) and b (M, D)."""
    mu1, mu2 = a.mean(0), b.mean(0)
    eps = 1e-6 * np.eye(a.shape[1])  # keeps sqrtm defined for a near-singular covariance
    s1, s2 = np.cov(a, rowvar=False) + eps, np.cov(b, rowvar=False) + eps
    root = linalg.sqrtm(s1 @ s2)
    root = root.real if np.iscomplexobj(root) else root
    return float(((mu1 - mu2) ** 2).sum() + np.trace(s1 + s2 - 2.0 * root))


def diversity(f: np.ndarray, rng: np.random.Generator, pairs: int = DIVERSITY_PAIRS) -> float:
    """Mean feature distance of ``pairs`` random pairs of distinct items."""
    i = rng.integers(len(f), size=pairs)
    j = (i + rng.integers(1, len(f), size=pairs)) % len(f)
    return float(np.linalg.norm(f[i] - f[j], axis=1).mean())


def r_precision(motion: np.ndarray, text: np.ndarray, group: np.ndarray) -> list[float]:
    """Top-1/2/3: how often a motion's own text is among the nearest 1/2/3 of itself and a pool of
    R_POOL - 1 texts of other groups, as the expectation over every such pool rather than one
    random draw. With n other-group texts of which m are nearer than its own (ties go to its own),
    the nearer ones in a pool of K = min(R_POOL - 1, n) drawn without replacement are
    hypergeometric, so the top-k probability is P(X < k) = hypergeom(n, m, K).cdf(k - 1)."""
    from scipy.spatial.distance import cdist
    from scipy.stats import hypergeom

    dist = cdist(motion, text)  # (N, N): motion i to text j
    own = np.diag(dist)[:, None]
    other = group[None] != group[:, None]
    n = other.sum(1)
    m = ((dist < own) & other).sum(1)
    k = np.minimum(R_POOL - 1, n)
    return [float(hypergeom(n, m, k).cdf(top - 1).mean()) for top in (1, 2, 3)]


def _budget(folder: str | os.PathLike) -> str:
    """The training budget a generator's checkpoint records ("N steps, H h")."""
    try:
        info = json.loads((Path(folder) / "generator.json").read_text()).get("info", {})
        return f"{info['step']} steps, {info['seconds'] / 3600:.2f} h"
    except (OSError, ValueError, KeyError):
        return "budget unknown"


def paired(a: dict, b: dict) -> dict:
    """Row a against row b over their shared generation seeds: Δ FID and Δ top-3 (a − b), each
    {"mean", "ci95", "n"}, and which row each interval shows better ("a", "b" or None: inside the
    noise)."""
    out = {}
    for key, lower in (("fid", True), ("top3", False)):
        xa, xb = a["per_seed"][key], b["per_seed"][key]
        d = _summary([x - y for x, y in zip(xa, xb)])
        lo, hi = d["mean"] - d["ci95"], d["mean"] + d["ci95"]
        wins_a = hi < 0 if lower else lo > 0
        wins_b = lo > 0 if lower else hi < 0
        out[key] = {**d, "better": "a" if wins_a else "b" if wins_b else None}
    return out


def _summary(values: list) -> dict:
    from hsi_sim.eval.tables import stat

    return stat(values)


def evaluate(policy: str, out: Path, corpus: str | None = None, train_corpus: str | None = None,
             ablations: dict | None = None, windows: int = 1200, reps: int = 3, seed: int = 0,
             compare: list[tuple[str, str]] | None = None, clip_every_s: float | None = None) -> dict:
    """results["interaction"]: {"rows": {name: {what, fid, diversity, multimodality, r_precision,
    per_seed}}, "pairs": [{a, b, fid, top3}], "note"}. ``compare``: the (a, b) rows to judge by
    :func:`paired` (default: each ablation against "ours"); ``clip_every_s``: clips also start this
    often inside each segment (default: at its start only)."""
    from hsi_sim.corpus.windows import CorpusWindows
    from hsi_sim.model.generator import MotionGenerator
    from hsi_sim.model.text import text_encoder
    from hsi_sim.paths import project_root

    corpus = Path(corpus or project_root() / "data" / "corpus" / "eval")
    train_corpus = Path(train_corpus or project_root() / "data" / "corpus" / "default")
    for what, folder in (("eval", corpus), ("train", train_corpus)):
        if not (folder / "index.json").is_file():
            return {"rows": {}, "note": f"not measured: no {what} corpus at {folder} (build it with `hsi-sim corpus "
                                        f"build`, README 'Training your own policy'); Table 3 needs real motion"}
    net = train_evaluator(train_corpus)
    ds = CorpusWindows(corpus, normalize=False)
    rng = np.random.default_rng(seed)
    every = max(1, round(clip_every_s * ds.spec.source_fps)) if clip_every_s else None
    starts = clip_starts(ds.corpus, ds.spec, every=every)
    if len(starts) > windows:
        starts = [starts[i] for i in sorted(rng.choice(len(starts), size=windows, replace=False))]
    texts = [ds.corpus.segments[k].texts[0] for _, k, _ in starts]
    group = np.unique(texts, return_inverse=True)[1]
    emb = text_encoder("minilm").encode(texts).astype(np.float32)
    with torch.no_grad():
        text_f = net.encode_text(torch.from_numpy(emb)).numpy()

    def feats(clips: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net.encode_motion(torch.from_numpy(motion_features(canonical(clips)))).numpy()

    real = feats(real_clips(ds.corpus, ds.spec, starts))
    rows = {}
    halves = [rng.permutation(len(real)) for _ in range(reps)]
    rows["real"] = {"what": "real eval motion (FID: two random halves)", "clips": len(real),
                    "fid": _summary([fid(real[h[: len(h) // 2]], real[h[len(h) // 2:]]) for h in halves]),
                    "diversity": _summary([diversity(real, np.random.default_rng([seed, r])) for r in range(reps)]),
                    "multimodality": _summary([]),
                    "r_precision": [_summary([v]) for v in r_precision(real, text_f, group)]}
    policies = {"ours": (policy, "the policy, model alone (no guides)")}
    for name, folder in (ablations or {}).items():
        policies[name] = (folder, f"ablation: {name.replace('_', ' ')} ({_budget(folder)})")
    policies["ours"] = (policy, f"the policy, model alone (no guides) ({_budget(policy)})")
    mm = [i for i in rng.permutation(len(starts))[:MM_CLIPS]]
    for name, (folder, what) in tqdm(policies.items(), desc="realism", unit="policy"):
        gen = MotionGenerator.load(folder)
        torch.set_num_threads(max(1, os.cpu_count() or 1))
        per = {"fid": [], "diversity": [], "r": []}
        for r in range(reps):
            f = feats(generate(gen, ds, starts, emb, seed=1000 * r + 1))
            per["fid"].append(fid(real, f))
            per["diversity"].append(diversity(f, np.random.default_rng([seed, r])))
            per["r"].append(r_precision(f, text_f, group))
        rep = [starts[i] for i in mm for _ in range(MM_SAMPLES)]
        f = feats(generate(gen, ds, rep, np.repeat(emb[mm], MM_SAMPLES, axis=0), seed=77)).reshape(len(mm), MM_SAMPLES, -1)
        within = [float(np.linalg.norm(c[:, None] - c[None], axis=-1)[np.triu_indices(MM_SAMPLES, 1)].mean()) for c in f]
        rows[name] = {"what": what, "folder": str(folder), "clips": len(starts), "fid": _summary(per["fid"]),
                      "diversity": _summary(per["diversity"]), "multimodality": _summary(within),
                      "r_precision": [_summary([x[i] for x in per["r"]]) for i in range(3)],
                      "per_seed": {"fid": per["fid"], "top3": [x[2] for x in per["r"]]}}
    pairs = [{"a": a, "b": b, **paired(rows[a], rows[b])}
             for a, b in (compare if compare is not None else [(name, "ours") for name in ablations or {}])]
    where = f"every {clip_every_s:g} s inside each segment" if clip_every_s else "from the segment start"
    note = (f"{len(starts)} interaction clips of {corpus.name} ({CLIP_WINDOWS} windows, 3 s each, {where}); features "
            f"of a contrastive evaluator trained on {train_corpus.name}; {reps} generations per row. "
            "Ablation rows name their training budget.")
    return {"rows": rows, "pairs": pairs, "note": note}
