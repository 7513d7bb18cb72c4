"""``python -m supervisory``: the command-line interface (the ``supervisory`` command)."""

from .app.cli import main

raise SystemExit(main())
