"""autoski: the application layer (config, episode runner, CLI, batch, reports) and, in ``autoski.foundation``,
the foundation below every layer (config schema loader, shared physical records, shared physics).

Importing this package imports nothing else (the layers import ``autoski.foundation``, never the application).
"""
