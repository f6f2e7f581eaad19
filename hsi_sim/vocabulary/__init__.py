"""What several layers share, below all of them: the stage kinds (:mod:`.stages`) and the
instruction texts (:mod:`.texts`). The corpus, the planner, the model, the rollout and the
evaluation import these from here; the corpus is a producer of data, not the vocabulary of the
house."""
