"""The plugin's errors: named, with the topic they are about (``field``)."""

from __future__ import annotations

from anyuser.errors import ExecutionError, ValidationError


class TopicError(ValidationError):
    """A topic the options name is missing, silent or of another type (at start)."""

    code = "topic_missing"


class SensorStale(ExecutionError):
    """Odometry or a sensor went silent while the robot moved: it was stopped."""

    code = "sensor_stale"


class SensorError(ExecutionError):
    """A sensor's data cannot be used while the robot moves (an encoding AnyUser does not read,
    no tf chain to place it): the robot was stopped."""

    code = "sensor_unusable"
