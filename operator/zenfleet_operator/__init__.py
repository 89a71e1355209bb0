"""The operator side: client API, console and log store (built on zenfleet_protocol)."""
