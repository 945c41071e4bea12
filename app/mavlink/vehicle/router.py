"""The message router: what a link hears goes to the other link, to this vehicle's services, or both.

A message addressed to somebody else is forwarded unchanged to the other link (a GCS's command
for the companion, the companion's STATUSTEXT for the GCS); one addressed to the vehicle or to
everybody goes to the one service that answers its type, by a table the services declare. A
message claiming to come from the vehicle itself is an impostor and is dropped.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Mapping, Sequence

from pymavlink.dialects.v20 import common as mavlink

from tpfc.app.mavlink.link import Endpoint, Handler

# what a service may raise for a well-formed message whose values nobody can use
UNUSABLE = (ValueError, TypeError, OverflowError, struct.error)


class Router:
    """Routes for the vehicle `me` = (system, component) between `links`, dispatching by type."""

    def __init__(
        self,
        me: tuple[int, int],
        links: Sequence[Endpoint],
        tables: Iterable[Mapping[str, Handler]],
        log: Callable[[str], None],
    ) -> None:
        self.me, self.links, self.log = me, links, log
        self.handlers: dict[str, Handler] = {}
        for table in tables:
            both = self.handlers.keys() & table.keys()
            if both:
                raise ValueError(f"two services answer {', '.join(sorted(both))}")
            self.handlers.update(table)

    def route(self, link: Endpoint, msg: mavlink.MAVLink_message) -> None:
        if (msg.get_srcSystem(), msg.get_srcComponent()) == self.me:
            link.dropped["spoofed"] += 1  # somebody else speaking as this vehicle
            return
        target = getattr(msg, "target_system", 0), getattr(msg, "target_component", 0)
        if target != self.me:
            for other in self.links:
                if other is not link:
                    other.write(msg.get_msgbuf())
        if target[0] not in (0, self.me[0]) or target[1] not in (0, self.me[1]):
            return
        handler = self.handlers.get(msg.get_type())
        if handler is None:
            return
        try:
            handler(link, msg)
        except UNUSABLE as err:
            link.dropped["rejected"] += 1
            self.log(f"rejected {msg.get_type()}: {err}")
