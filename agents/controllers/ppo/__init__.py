"""PPO controllers: the policy wrapper (:mod:`.policy`), the network and algorithm classes
(:mod:`.smooth`, :mod:`.symmetric`, :mod:`.asymmetric`) and the run-folder format
(:mod:`.run`)."""
