"""Layer 5, user-defined layers: the plugin API (:mod:`.contract`), how layers are found by name
(:mod:`.registry`), the stack that runs them each tick (:mod:`.stack`), and the built-ins
(:mod:`.gripper`, :mod:`.patrol`, :mod:`.follow`)."""
