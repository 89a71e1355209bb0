"""The world simulator: scenario schema, physics, sensors (pure) and its Zenoh service."""
