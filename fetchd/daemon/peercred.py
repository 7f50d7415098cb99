"""Who is on the other end of the socket (SO_PEERCRED), and may they talk to us.

File mode 0660 already keeps strangers off the socket; the credential check is
the second wall, and the one that still holds when the socket is passed by
systemd or the mode is loosened by mistake. A peer is allowed when any of:

* its uid is in ``daemon.allow_uids`` (default ``[0]``: root);
* its primary gid, or one of its supplementary groups, is in ``daemon.allow_gids``;
* that gid/group is the group owning the socket file (the deployment grants
  access by putting operators in that group, e.g. ``fetchd``);
* its uid is the daemon's own uid (the daemon's user can always manage it).

The last two rules are constructor options of :class:`PeerPolicy` so tests can
build a policy that rejects the test process. Supplementary groups come from
``/proc/PID/status``; if that is unreadable (peer in another pid namespace, or
already gone) only the primary gid counts — the check fails closed.
"""

from __future__ import annotations

import os
import socket
import struct
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

_UCRED = struct.Struct("3i")  # struct ucred {pid_t pid; uid_t uid; gid_t gid;}


@dataclass(frozen=True)
class PeerCred:
    pid: int
    uid: int
    gid: int
    groups: frozenset[int] = frozenset()

    def describe(self) -> str:
        return f"uid {self.uid} gid {self.gid}"


def peer_credentials(sock: Any) -> PeerCred:
    """Credentials of the process that connected ``sock`` (a connected AF_UNIX socket)."""
    raw = sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, _UCRED.size)
    pid, uid, gid = _UCRED.unpack(raw)
    return PeerCred(pid, uid, gid, frozenset(_supplementary_groups(pid)))


def _supplementary_groups(pid: int) -> list[int]:
    if pid <= 0:
        return []
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Groups:"):
                    return [int(g) for g in line.split()[1:] if g.isdigit()]
    except OSError:
        pass  # peer vanished or /proc hidden: fall back to the primary gid only
    return []


@dataclass(frozen=True)
class PeerPolicy:
    """The allow-list; build it with :meth:`from_config`."""

    uids: frozenset[int] = frozenset()
    gids: frozenset[int] = frozenset()
    description: str = field(default="", compare=False)

    @classmethod
    def from_config(cls, config: Mapping[str, Any], *, socket_gid: int | None = None,
                    allow_own_uid: bool = True, allow_socket_group: bool = True) -> "PeerPolicy":
        """``config`` is the whole fetchd config (its ``daemon`` section is read)."""
        daemon = config["daemon"]
        uids = set(daemon.get("allow_uids", []))
        gids = set(daemon.get("allow_gids", []))
        if allow_own_uid:
            uids.add(os.getuid())
        if allow_socket_group and socket_gid is not None:
            gids.add(socket_gid)
        desc = (f"uids {sorted(uids) or 'none'}, gids {sorted(gids) or 'none'}")
        return cls(frozenset(uids), frozenset(gids), desc)

    def allows(self, cred: PeerCred) -> bool:
        if cred.uid in self.uids:
            return True
        return bool(({cred.gid} | set(cred.groups)) & self.gids)

    def denial(self, cred: PeerCred) -> str:
        return f"permission denied: {cred.describe()} not in allow-list"

    @staticmethod
    def of(uids: Iterable[int], gids: Iterable[int]) -> "PeerPolicy":
        u, g = frozenset(uids), frozenset(gids)
        return PeerPolicy(u, g, f"uids {sorted(u) or 'none'}, gids {sorted(g) or 'none'}")
