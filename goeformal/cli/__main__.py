"""``python -m goeformal.cli``."""

from goeformal.cli import main

raise SystemExit(main())
