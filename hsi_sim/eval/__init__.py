"""The evaluation harness (``hsi-sim eval``): trials drawn per suite, run per row (ours, its
ablations and baselines), judged strictly on the played body, aggregated into the paper's tables.

- ``trials.py``  which scenes and which seeded trials each suite runs (nothing is skipped silently);
- ``runner.py``  one trial × one row -> a JSON-able record (what the rollout did and the metrics);
- ``realism.py`` Table 3: the text–motion feature evaluator and FID / Diversity / MultiModality /
  R-precision on the eval corpus;
- ``tables.py``  records -> results.json and results.md (mean ± 1.96σ/√n);
- ``harness.py`` resumable per-trial records, worker processes, the progress bar, the pictures.
"""
