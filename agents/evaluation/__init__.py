"""Evaluation of controllers: the episode suites (:mod:`.suites`), the batched episodes and their
metrics (:mod:`.episodes`) and single rollouts (:mod:`.rollouts`)."""
