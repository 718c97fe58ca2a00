"""Deprecated alias of :mod:`anyuser.wire` (kept for one release; removed in 0.3).

Import ``Job``, ``parse_job``, ``parse_sketch`` and the message structs from
``anyuser.wire`` instead.
"""

from __future__ import annotations

import warnings

from anyuser.wire import *  # noqa: F403
from anyuser.wire import __all__ as __all__

warnings.warn("anyuser.job is deprecated: import from anyuser.wire", DeprecationWarning, stacklevel=2)
