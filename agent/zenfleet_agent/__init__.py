"""One robot: its layered controller (pure) and the agent service that runs it over Zenoh.

The paper's layers, by folder:

- :mod:`.controllers.paper` — L0 motion control, L1 obstacle avoidance, L2 drive toward goal,
  behaviour arbitration and the L3 enables, as the paper writes them;
- :mod:`.controllers.extensions` — what the default controller adds to the paper (openings,
  giving way, the mover shield, foresight from Layer-6 neighbours, the echo tracker);
- :mod:`.controllers.baselines` — the controllers it is measured against;
- :mod:`.memory` — L4, the durable data log and the server that hands it out;
- :mod:`.user_layers` — L5, user-defined layers (the plugin API and the built-ins);
- :mod:`.comms` — L6, commands (which also set L3's enables) and the other agents' states.

:mod:`.runtime` is the pure loop that ties them together for one observation; :mod:`.service`
is its Zenoh adapter and :mod:`.cli` the ``zenfleet agent`` command.
"""
