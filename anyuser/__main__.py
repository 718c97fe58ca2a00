"""``python -m anyuser``."""

import sys

from anyuser.cli import main

sys.exit(main())
