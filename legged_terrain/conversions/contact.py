"""ContactState messages <-> the contact core (hade_impedance.contact.ContactEvent)."""

import functools
import math
import struct

from legged_terrain_msgs.msg import ContactState

from hade_impedance.contact import ContactEvent
from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import NS_PER_S, s_to_ns, s_to_stamp


def contact_event_to_msg(event: ContactEvent) -> ContactState:
    """Return a ContactState for a phase change (stamp: the sample where the phase began)."""
    msg = ContactState()
    msg.header.stamp = s_to_stamp(max(event.t, 0.0))
    msg.header.frame_id = f'{event.leg}_foot'
    msg.leg = event.leg
    msg.phase = int(event.phase)
    msg.step_index = int(event.step_index)
    if math.isfinite(event.touchdown_t):
        msg.touchdown_stamp = s_to_stamp(max(event.touchdown_t, 0.0))
    msg.force_n = float(event.force_n)
    msg.threshold_n = float(event.threshold_n)
    return msg


@functools.lru_cache(maxsize=64)   # one per leg: never many
def _layout(leg: str) -> tuple[struct.Struct, bytes, bytes]:
    """Return the struct of a ContactState's CDR bytes for ``leg``, and its two strings."""
    frame_b, leg_b = f'{leg}_foot'.encode(), leg.encode()
    fields = cdr.StructLayout()
    fields.field('iI', 8, 4)             # header.stamp
    fields.string(frame_b)               # header.frame_id
    fields.string(leg_b)
    fields.field('B', 1, 1)              # phase
    fields.field('I', 4, 4)              # step_index
    fields.field('iI', 8, 4)             # touchdown_stamp
    fields.field('dd', 16, 8)            # force_n, threshold_n
    return fields.struct(), frame_b, leg_b


def contact_to_cdr(leg: str, phase: int, step_index: int, t: float, touchdown_t: float,
                   force_n: float, threshold_n: float) -> bytes:
    """Return the CDR bytes of the ContactState of these ContactEvent fields (little endian).

    What :func:`contact_event_to_cdr` returns for a ContactEvent with these fields; for the
    batches of the offline processor, which have the fields and no event object.

    Raises:
        ValueError: a phase time that is NaN (as ``contact_event_to_msg``).
        struct.error: a phase or step index outside its unsigned type.
    """
    layout, frame_b, leg_b = _layout(leg)
    touchdown_ns = s_to_ns(max(touchdown_t, 0.0)) if math.isfinite(touchdown_t) else 0
    return layout.pack(cdr.LITTLE_ENDIAN_HEADER, *divmod(s_to_ns(max(t, 0.0)), NS_PER_S),
                       len(frame_b) + 1, frame_b, len(leg_b) + 1, leg_b, int(phase),
                       int(step_index), *divmod(touchdown_ns, NS_PER_S), float(force_n),
                       float(threshold_n))


def contact_event_to_cdr(event: ContactEvent) -> bytes:
    """Return the CDR bytes of ``contact_event_to_msg(event)`` (little endian).

    rclpy decodes them into that message (they differ from its own serialization only in the
    uninitialised padding). The contact detectors publish these bytes: building the message
    object and serializing it cost more than the detection itself.

    Raises:
        ValueError: a phase time that is NaN (as ``contact_event_to_msg``).
        struct.error: a phase or step index outside its unsigned type.
    """
    return contact_to_cdr(event.leg, event.phase, event.step_index, event.t, event.touchdown_t,
                          event.force_n, event.threshold_n)


__all__ = ['contact_event_to_cdr', 'contact_event_to_msg', 'contact_to_cdr']
