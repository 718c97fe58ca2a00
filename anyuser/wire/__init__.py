"""The wire: versioned messages (:mod:`anyuser.wire.messages`) and job validation
(:mod:`anyuser.wire.validate`). Everything a client in another language needs is in
``anyuser/wire/schemas/`` (JSON Schema, generated from the message structs)."""

from __future__ import annotations

from anyuser.wire.validate import *  # noqa: F403
from anyuser.wire.validate import __all__ as __all__
