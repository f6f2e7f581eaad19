"""What several layers share, below all of them: the stage kinds (:mod:`.stages`), the
instruction texts (:mod:`.texts`), the motion types and distances the corpus and the planner both
use (:mod:`.actions`) and the grasp frame (:mod:`.grasp`). The corpus, the planner, the model, the rollout and the
evaluation import these from here; the corpus is a producer of data, not the vocabulary of the
house."""
