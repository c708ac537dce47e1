"""`python -m choreolang` is the `choreo` command."""

from choreolang.cli import main

raise SystemExit(main())
