"""One robot: its layered controller (pure) and the agent service that runs it over Zenoh."""
