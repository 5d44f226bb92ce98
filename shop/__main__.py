"""``python -m shop``: see :mod:`shop.cli`."""

from .cli import main

raise SystemExit(main())
