"""Layer 6, communication: the operator's commands, which also set Layer 3's enables
(:mod:`.commands`), and the other agents' broadcast states (:mod:`.neighbours`)."""
