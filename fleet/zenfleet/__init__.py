"""The `zenfleet` command: router, launcher (`up`) and the per-process verbs."""
