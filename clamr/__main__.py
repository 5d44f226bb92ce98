"""``python -m clamr``."""

from .cli import main

raise SystemExit(main())
