"""Reports on evaluation runs: leaderboard tables, statistics, plots, static HTML pages.

Pure modules (``runs``, ``stats``, ``tables``, ``compare``, ``html``) hold the logic; the
``*_cmd`` modules are thin CLI wrappers. Importing any of them imports no matplotlib backend
and touches no disk: plotting imports matplotlib inside its functions.
"""
