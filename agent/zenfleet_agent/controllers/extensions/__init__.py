"""What the default controller adds to the paper's layers, each its own pure module:
gaps driven through (:mod:`.openings`), giving way to non-yielding movers (:mod:`.give_way`),
the command checked against them (:mod:`.mover_shield`), foresight from the Layer-6
neighbours (:mod:`.neighbour_prediction`) and the echo tracker (:mod:`.prediction`)."""
