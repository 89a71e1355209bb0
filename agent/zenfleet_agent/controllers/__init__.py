"""Controllers: the contract every controller implements (:mod:`.contract`), the paper's
layered controller (:mod:`.paper`), what the default adds to it (:mod:`.extensions`), the
baselines (:mod:`.baselines`), and the names they are chosen by (:mod:`.registry`)."""
