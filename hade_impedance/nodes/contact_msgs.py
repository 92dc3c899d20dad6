"""ContactState messages <-> the contact core (hade_impedance.contact.ContactEvent)."""

import math

from legged_terrain_msgs.msg import ContactState

from hade_impedance.contact import ContactEvent
from legged_terrain.ros.time import s_to_stamp


def contact_event_to_msg(event: ContactEvent) -> ContactState:
    """Return a ContactState for a phase change (stamp: the sample where the phase began).

    The touchdown stamp stays zero while there was no touchdown (``touchdown_t`` NaN); times
    before 0 s are stamped 0.

    Raises:
        ValueError: a phase time that is NaN.
    """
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


__all__ = ['contact_event_to_msg']
