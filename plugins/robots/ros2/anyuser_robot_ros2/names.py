"""ROS 2 names: validation and resolution of topic names against a node's namespace."""

from __future__ import annotations

import re

from anyuser.errors import ValidationError

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _check(name: str, what: str, field: str) -> None:
    body = name[1:] if name.startswith("/") else name
    tokens = body.split("/") if body else []
    if (
        not isinstance(name, str)
        or (not tokens and name != "/")
        or any(_TOKEN.fullmatch(t) is None for t in tokens)
        or "__" in name
    ):
        raise ValidationError(
            f"{what} {name!r} is not a ROS 2 name (tokens of letters, digits and "
            "'_', not starting with a digit, separated by '/')",
            code="invalid_option",
            field=field,
        )


def namespace(ns: str, field: str = "options.namespace") -> str:
    """A node namespace, absolute: ``''`` or ``/`` → ``/``; ``robot1`` → ``/robot1``."""
    ns = "/" + ns.strip("/") if ns.strip("/") else "/"
    if ns != "/":
        _check(ns, "namespace", field)
    return ns


def node_name(name: str, field: str = "options.node_name") -> str:
    """A node's base name (one token)."""
    if not isinstance(name, str) or _TOKEN.fullmatch(name) is None or "__" in name:
        raise ValidationError(
            f"node name {name!r} is not one ROS 2 token", code="invalid_option", field=field
        )
    return name


def resolve(topic: str, ns: str, field: str) -> str:
    """The fully qualified name of ``topic`` in namespace ``ns``: absolute names stay, relative
    ones go under the namespace (``cmd_vel`` in ``/robot1`` → ``/robot1/cmd_vel``); ``~`` (the
    node's private namespace) is not offered."""
    if not topic or topic.endswith("/") or topic.startswith("~"):
        raise ValidationError(
            f"topic {topic!r} is not a ROS 2 topic name", code="invalid_option", field=field
        )
    full = topic if topic.startswith("/") else ns.rstrip("/") + "/" + topic
    _check(full, "topic", field)
    return full
