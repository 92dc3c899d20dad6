# Contact phase of one leg, published on <leg>/contact at every phase change (an event topic,
# reliable, depth 10). The phases are those of the FROG-I paper; touchdown and lift-off are
# detected from the normal foot force against a threshold learned while the leg is in the air
# (HADE paper, Fig. 2), with hysteresis and debounce.

# stamp: message time (source clock) of the sample at which the new phase began.
# frame_id: the foot frame, '<leg>_foot'.
std_msgs/Header header

# Leg name as used in topic names, e.g. 'hade', 'rf', 'lf', 'rh', 'lh'.
string leg

uint8 PHASE_UNKNOWN = 0     # no decision yet (initialization, or input lost)
uint8 PHASE_SWING = 1       # foot in the air
uint8 PHASE_COLLIDING = 2   # first part of contact: impact, force rising
uint8 PHASE_STANCE = 3      # supporting contact after the impact
uint8 PHASE_RECOVERING = 4  # force falling towards lift-off
uint8 phase

# Contact count of this leg since the node started: incremented at each touchdown, 0 before the
# first one. Every per-step message of this leg carries the same index for the same contact.
uint32 step_index

# Message time of the touchdown that opened the current (or last) contact; zero before the first.
builtin_interfaces/Time touchdown_stamp

# Normal contact force at the transition sample, offset removed, N (positive pressing the ground).
float64 force_n

# Touchdown threshold in use, N (offset removed).
float64 threshold_n
