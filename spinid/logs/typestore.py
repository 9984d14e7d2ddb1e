"""Message-type registry: ROS standard types plus the definitions spinid ships.

Non-standard types used by the topic profiles (``mav_msgs``, ``mavros_msgs``, ``px4_msgs``,
``spinid_msgs``) ship as ``.msg`` files under ``spinid/data/msg/<pkg>/msg/``. A user's
``--msg-dir`` adds more (same layout, or flat ``.msg`` files named ``<pkg>/msg/<Name>.msg``
relative to the directory). Definitions embedded in a bag win over both (readers pass them to
rosbags' AnyReader, which prefers the bag's own).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from spinid.errors import LogError
from spinid.resources import data_path

SHIPPED_MSG_DIR = data_path("msg")


def _msg_files(root: Path) -> Iterable[tuple[str, Path]]:
    """Yield ``(type_name, path)`` for every ``<pkg>/msg/<Name>.msg`` below ``root``."""
    for path in sorted(root.rglob("*.msg")):
        if path.parent.name == "msg" and path.parent.parent != root:
            yield f"{path.parent.parent.name}/msg/{path.stem}", path
        else:
            raise LogError(f"{path}: message files must be laid out as <package>/msg/<Name>.msg")


def message_definitions(msg_dirs: Iterable[str | Path] = ()) -> dict[str, str]:
    """Shipped definitions, overridden by those found in ``msg_dirs`` (later wins)."""
    defs: dict[str, str] = {}
    for root in (SHIPPED_MSG_DIR, *map(Path, msg_dirs)):
        if not root.is_dir():
            raise LogError(f"{root}: --msg-dir is not a directory")
        for name, path in _msg_files(root):
            defs[name] = path.read_text()
    return defs


def make_typestore(msg_dirs: Iterable[str | Path] = (), *, ros1: bool = False) -> Typestore:
    """A rosbags typestore (ROS 2 Humble or ROS 1 Noetic base) with spinid's and the user's
    message definitions registered."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types: dict = {}
    for name, text in message_definitions(msg_dirs).items():
        try:
            types.update(get_types_from_msg(text, name))
        except Exception as exc:  # rosbags raises several parser errors
            raise LogError(f"{name}: cannot parse message definition ({exc})") from None
    store.register(types)
    return store


def referenced_types(fields) -> list[str]:
    """Message types a definition's fields refer to."""
    out = []
    for _, (node, detail) in fields:
        if node == Nodetype.NAME:
            out.append(detail)
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.NAME:
            out.append(detail[0][1])
    return out


def completed_definitions(embedded: dict, needed: Iterable[str],
                          msg_dirs: Iterable[str | Path] = (), *, ros1: bool = False,
                          base: Typestore | None = None) -> tuple[dict, set[str]]:
    """Definitions (name -> rosbags parse tree) for decoding ``needed`` types of one log.

    Definitions embedded in the log (``embedded``) win; types they do not cover come from
    :func:`make_typestore` (user ``msg_dirs``, then spinid's shipped ones, then the ROS base
    distribution). Returns them with the set of type names (``needed`` or referenced by
    them) that no source defines. ``base``: an already built ``make_typestore(msg_dirs,
    ros1=ros1)`` to reuse.
    """
    base = base if base is not None else make_typestore(msg_dirs, ros1=ros1)
    chosen: dict = {}
    missing: set[str] = set()
    todo = list(needed)
    while todo:
        name = todo.pop()
        if name in chosen or name in missing:
            continue
        definition = embedded.get(name) or base.fielddefs.get(name)
        if definition is None:
            missing.add(name)
            continue
        chosen[name] = definition
        todo.extend(referenced_types(definition[1]))
    return chosen, missing


def typestore_of(definitions: dict) -> Typestore:
    """A rosbags typestore holding exactly ``definitions``."""
    store = get_typestore(Stores.EMPTY)
    store.register(definitions)
    return store
