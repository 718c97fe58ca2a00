"""``python -m anyuser``: the CLI."""

import sys

from anyuser.cli import main

sys.exit(main())
