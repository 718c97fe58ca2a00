"""Services and actions in rosbags' type stores, named and hashed as rosidl makes them.

rosbags holds the standard messages but no services or actions (and not ``control_msgs``). A
service ``pkg/srv/Name`` is, to rosidl, four types: ``Name_Request``, ``Name_Response``,
``Name_Event`` (``service_msgs/ServiceEventInfo info``, the request and the response each as a
sequence of at most one) and ``Name`` itself, a struct of ``request_message``,
``response_message`` and ``event_message``, whose RIHS01 hash is the one rmw_zenoh puts in the
service's key. An action ``pkg/action/Name`` is its Goal, Result and Feedback, two services
(``Name_SendGoal``, ``Name_GetResult``) and ``Name_FeedbackMessage``. The definitions read here are
upstream's own files, in this folder (its README says whence).

rosbags hashes a ``char`` field as REP 2011's ``char`` type, where rosidl reads ``.msg`` ``char`` as
``uint8`` (its IDL mapping): :func:`install` mends the store (same bytes on the wire), which makes
``service_msgs/msg/ServiceEventInfo``, and so every service hash, come out as rosidl's.
"""

from __future__ import annotations

from importlib.resources import files
from typing import Any

UUID = "unique_identifier_msgs/msg/UUID"


def sections(text: str) -> list[str]:
    """The parts of a ``.srv`` / ``.action`` text between its ``---`` lines."""
    parts: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip() == "---":
            parts.append([])
        else:
            parts[-1].append(line)
    return ["\n".join(p) for p in parts]


def _parse(texts: dict[str, str]) -> dict[str, Any]:
    """Types from ``.msg`` texts by full name (``pkg/srv/X``, ``pkg/action/X`` too).

    rosbags' parser takes ``pkg/msg/X`` names only, and resolves a relative field type in the
    package's ``msg`` folder (as rosidl does): each text is parsed as ``pkg/msg/X``, then it and the
    references to it are renamed to the kind it belongs to."""
    from rosbags.typesys import get_types_from_msg

    def placeholder(name: str) -> str:
        pkg, _, typ = name.split("/")
        return f"{pkg}/msg/{typ}"

    rename = {placeholder(n): n for n in texts}
    # a full ``pkg/srv/X`` field type comes out of the parser as ``pkg/srv/msg/X``
    for n in texts:
        pkg, kind, typ = n.split("/")
        rename[f"{pkg}/{kind}/msg/{typ}"] = n
    parsed: dict[str, Any] = {}
    for name, text in texts.items():
        parsed.update(get_types_from_msg(text, placeholder(name)))

    def fix(spec: Any) -> Any:
        if isinstance(spec, str):
            return rename.get(spec, spec)
        if isinstance(spec, tuple):
            return tuple(fix(s) for s in spec)
        return spec

    return {rename.get(k, k): (consts, [(f, fix(s)) for f, s in fields])
            for k, (consts, fields) in parsed.items()}


def service_texts(name: str, request: str, response: str) -> dict[str, str]:
    """The four ``.msg`` texts of service type ``name`` (``pkg/srv/Name`` or an action's)."""
    return {
        f"{name}_Request": request,
        f"{name}_Response": response,
        f"{name}_Event": f"service_msgs/ServiceEventInfo info\n{name}_Request[<=1] request\n"
                         f"{name}_Response[<=1] response",
        name: f"{name}_Request request_message\n{name}_Response response_message\n{name}_Event event_message",
    }


def action_texts(name: str, text: str) -> dict[str, str]:
    """Every ``.msg`` text of action type ``name`` (``pkg/action/Name``) from its ``.action`` text."""
    goal, result, feedback = sections(text)
    out = {f"{name}_Goal": goal, f"{name}_Result": result, f"{name}_Feedback": feedback}
    out |= service_texts(f"{name}_SendGoal", f"{UUID} goal_id\n{name}_Goal goal",
                         "bool accepted\nbuiltin_interfaces/Time stamp")
    out |= service_texts(f"{name}_GetResult", f"{UUID} goal_id", f"int8 status\n{name}_Result result")
    out[f"{name}_FeedbackMessage"] = f"{UUID} goal_id\n{name}_Feedback feedback"
    out[name] = (f"{name}_Goal goal\n{name}_Result result\n{name}_Feedback feedback\n"
                 f"{name}_SendGoal send_goal_service\n{name}_GetResult get_result_service\n"
                 f"{name}_FeedbackMessage feedback_message")
    return out


def shipped_texts() -> dict[str, str]:
    """The ``.msg`` texts of every definition in this folder, messages first."""
    out: dict[str, str] = {}
    here = files(__package__)
    entries = sorted((p for p in here.iterdir() if p.name.count("__") == 2), key=lambda p: p.name)
    for ext in (".msg", ".srv", ".action"):
        for p in entries:
            if not p.name.endswith(ext):
                continue
            pkg, kind, typ = p.name[: -len(ext)].split("__")
            name, text = f"{pkg}/{kind}/{typ}", p.read_text()
            if ext == ".msg":
                out[name] = text
            elif ext == ".srv":
                out |= service_texts(name, *sections(text))
            else:
                out |= action_texts(name, text)
    return out


def _char_as_uint8(store: Any) -> None:
    from rosbags.typesys.base import Nodetype

    def fix(spec: Any) -> Any:
        if spec == (Nodetype.BASE, ("char", 0)):
            return (Nodetype.BASE, ("uint8", 0))
        if isinstance(spec, tuple):
            return tuple(fix(s) for s in spec)
        return spec

    for name, (consts, fields) in list(store.fielddefs.items()):
        if "'char'" in repr(fields):
            store.fielddefs[name] = (consts, [(f, fix(s)) for f, s in fields])


def install(store: Any, extra: dict[str, str] | None = None) -> None:
    """Mend ``char`` and register the shipped definitions (and ``extra`` texts) in ``store``, once."""
    if not getattr(store, "_anyuser_interfaces", False):
        _char_as_uint8(store)
        store.register(_parse(shipped_texts()))
        store._anyuser_interfaces = True
    if extra:
        new = {k: v for k, v in extra.items() if k not in store.fielddefs}
        if new:
            store.register(_parse(new))
