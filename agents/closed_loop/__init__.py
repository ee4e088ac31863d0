"""The closed-loop pole check: the sampled loop and its Jacobian (:mod:`.loop`, with the loop of
a configured environment), the equilibrium, poles, pass rule and margins per wind
(:mod:`.check`) and the report (:mod:`.report`). It reaches a controller only through the
interface of :mod:`agents.controllers.base` (``act``, the memory, and the optional
``jacobians`` and ``act_unclipped``)."""
