"""Layer 4, long-term memory: the agent's durable data log (:mod:`.store`, one SQLite database
per agent) and the server that hands it out on ``@log`` (:mod:`.server`)."""
