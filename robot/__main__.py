"""``python -m robot``."""

from .cli import main

raise SystemExit(main())
