"""One error hierarchy for the whole library.

Every error carries a machine-readable ``code``, a human ``message`` and, where one
input field is to blame, the ``field`` path (``sketch.strokes[3]``). The CLI and the
robot worker turn these into ``anyuser.error/1`` messages; the library never prints.
"""

from __future__ import annotations

from typing import Any


class AnyuserError(Exception):
    """Base of every error AnyUser raises on purpose.

    Args:
        message: What went wrong, for a person.
        code: Stable machine-readable code (snake_case).
        field: Dotted path of the offending input field, if any.
    """

    code: str = "anyuser_error"

    def __init__(self, message: str, *, code: str | None = None, field: str | None = None):
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code
        self.field = field

    def to_dict(self) -> dict[str, Any]:
        """The error as the body of an ``anyuser.error/1`` message."""
        return {"code": self.code, "message": self.message, "field": self.field}

    def __str__(self) -> str:
        where = f" (field: {self.field})" if self.field else ""
        return f"{self.code}: {self.message}{where}"


class MissingExtraError(AnyuserError):
    """A feature needs an optional dependency that is not installed: the error names the extra
    to install (``pip install 'anyuser[learned]'``).

    Attributes:
        extra: The extra that brings it.
        module: The module that could not be imported.
    """

    code = "missing_extra"

    def __init__(self, what: str, *, extra: str, module: str, field: str | None = None):
        super().__init__(f"{what} needs {module}, which is not installed: pip install 'anyuser[{extra}]'",
                         field=field)
        self.extra, self.module = extra, module


def require(module: str, *, extra: str, what: str, field: str | None = None) -> Any:
    """Import ``module`` (an optional dependency) or raise :class:`MissingExtraError`."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(what, extra=extra, module=module, field=field) from None


class PluginError(AnyuserError):
    """A plugin failed to load or registered something invalid."""

    code = "plugin_error"


class DuplicateNameError(PluginError):
    """Two registrations used the same name in one registry."""

    code = "duplicate_name"


class UnknownNameError(PluginError):
    """A name was looked up that no plugin registered.

    Attributes:
        known: The names that are registered, sorted.
    """

    code = "unknown_name"

    def __init__(self, message: str, *, known: list[str], code: str | None = None,
                 field: str | None = None):
        super().__init__(message, code=code, field=field)
        self.known = known


class ValidationError(AnyuserError):
    """Input (a job, a sketch, a camera file, parameters) failed validation."""

    code = "invalid_input"


class CameraError(ValidationError):
    """A camera model is invalid or a pixel cannot be grounded on the work plane."""

    code = "camera_error"


class RegistrationError(ValidationError):
    """The user's photo could not be registered to the robot's; ``figures`` says how far off.

    Attributes:
        figures: What the attempt measured (keypoints, matches, inliers, rms_px, spread).
    """

    code = "registration_failed"

    def __init__(self, message: str, *, figures: dict[str, Any] | None = None, code: str | None = None,
                 field: str | None = "image"):
        super().__init__(message, code=code, field=field)
        self.figures = dict(figures or {})

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "details": self.figures}


class ExecutionError(AnyuserError):
    """Executing a job failed in a way the outcome records cannot express."""

    code = "execution_error"


class WorkPlaneError(ExecutionError):
    """A job's work plane is not one the robot can work on now (no table in front of it, a table
    it cannot park at, something in the way there): the reason names why. None of the job's
    segments ran; the robot may have moved on its way to the plane and stopped where it says."""

    code = "plane_unreachable"


class JobError(ValidationError):
    """A job (or sketch) failed validation; see ``code`` and ``field``."""

    code = "invalid_job"


class JobCancelled(AnyuserError):
    """The job was cancelled or e-stopped while a macro ran."""

    code = "cancelled"


class TransportError(AnyuserError):
    """A Zenoh session could not be opened, or a robot did not answer."""

    code = "transport_error"


class JournalError(AnyuserError):
    """A worker's journal could not be opened or written."""

    code = "journal_error"


class JournalCorrupt(JournalError):
    """The journal file is not a sound SQLite journal (overwritten, truncated, not a database)."""

    code = "journal_corrupt"


class RemoteError(AnyuserError):
    """A robot answered with an ``anyuser.error/1`` message (its code, message, field).

    Attributes:
        details: The figures behind the refusal, when the robot sent any.
    """

    def __init__(self, message: str, *, code: str | None = None, field: str | None = None,
                 details: dict[str, Any] | None = None):
        super().__init__(message, code=code, field=field)
        self.details = details

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        return {**d, "details": self.details} if self.details else d
