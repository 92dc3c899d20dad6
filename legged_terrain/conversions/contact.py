"""ContactState messages <-> the contact core (hade_impedance.contact.ContactEvent)."""

import math
import struct

from legged_terrain_msgs.msg import ContactState

from hade_impedance.contact import ContactEvent
from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import s_to_ns, s_to_stamp

_PHASE = struct.Struct('<B')
_STEP = struct.Struct('<I')
_TWO_DOUBLES = struct.Struct('<dd')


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


def contact_event_to_cdr(event: ContactEvent) -> bytes:
    """Return the CDR bytes of ``contact_event_to_msg(event)`` (little endian).

    rclpy decodes them into that message. The contact detectors publish these bytes: building
    the message object and serializing it cost more than the detection itself.

    Raises:
        ValueError: a phase time that is NaN (as ``contact_event_to_msg``).
        struct.error: a phase or step index outside its unsigned type.
    """
    out = bytearray(cdr.LITTLE_ENDIAN_HEADER)
    cdr.put_stamped_header(out, s_to_ns(max(event.t, 0.0)), f'{event.leg}_foot')
    cdr.put_string(out, event.leg)
    out += _PHASE.pack(int(event.phase))
    cdr.pad(out, 4)
    out += _STEP.pack(int(event.step_index))
    touchdown = event.touchdown_t
    cdr.put_time(out, s_to_ns(max(touchdown, 0.0)) if math.isfinite(touchdown) else 0)
    cdr.pad(out, 8)
    out += _TWO_DOUBLES.pack(float(event.force_n), float(event.threshold_n))
    return bytes(out)


__all__ = ['contact_event_to_cdr', 'contact_event_to_msg']
