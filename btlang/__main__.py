"""``python -m btlang``."""

from btlang.cli import main

raise SystemExit(main())
