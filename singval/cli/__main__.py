"""``python -m singval.cli``."""

from singval.cli.commands import main

raise SystemExit(main())
