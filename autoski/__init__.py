"""autoski: the application layer (config, episode runner, CLI, batch, reports).

Importing this package imports nothing else (the layers import ``autoski.config``).
"""
