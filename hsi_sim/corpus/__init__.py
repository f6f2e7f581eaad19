"""The motion corpus: real clips composed and adapted into multi-stage, text-annotated
interactions in our scenes (motion synthesis per stage, annotations, on-disk format)."""
