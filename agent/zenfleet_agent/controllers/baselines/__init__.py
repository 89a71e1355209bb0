"""The controllers the paper's is measured against: artificial potential fields (:mod:`.apf`),
ORCA (:mod:`.orca`, with the optional ``pyrvo``), straight to the goal (:mod:`.straight`) and a
plain go-to-goal (:mod:`.gotogoal`)."""
