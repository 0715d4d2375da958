"""Batch autonomy regression: courses x config variants on a process pool or Ray, results in SQLite.

Modules, one role each:

- ``episode``: the unit of work (``EpisodeTask`` -> ``EpisodeOutcome``), hashes, episode seeds, the
  default closed-loop episode function and the wrapper every backend runs it through;
- ``matrix``: the matrix file (base overrides and axes) to config variants, validated by the config loader;
- ``plan``: courses (generated seeds or a directory of course files) x variants to the episode plan;
- ``store``: the SQLite results store (WAL; one row per episode, committed when it ends; resume);
- ``backends``: where episodes run (``local``: a spawn process pool with timeouts and crash isolation;
  ``ray_backend``: Ray tasks with retries);
- ``runner``: a plan through a backend into the store, with a progress bar;
- ``compare``: paired comparison of two batches with bootstrap confidence intervals and tolerances;
- ``report``: an HTML report with plots, and the Parquet export;
- ``cli``: the ``autoski batch``, ``autoski compare`` and ``autoski report`` commands.
"""
