# What the robot knows about the ground under it: the planner's topic, terrain/estimate.
# Latched: RELIABLE + TRANSIENT_LOCAL + KEEP_LAST depth 1, so a subscriber that joins late gets
# the latest estimate at once. Published after each classified step (about once per step) and
# whenever the estimate changes status.

# stamp: message time of the evidence (end of the step window that was classified).
# frame_id: '' (the estimate is about the ground under the whole robot).
std_msgs/Header header

string LABEL_UNKNOWN = "unknown"

# Substrate label, one of class_names, or 'unknown' when no class can be given (see status).
string label

uint8 STATUS_OK = 0               # label is the classifier's decision with enough confidence
uint8 STATUS_UNKNOWN = 1          # no evidence yet, or the input could not be classified
uint8 STATUS_LOW_CONFIDENCE = 2   # label given, but confidence under the node's threshold
uint8 STATUS_STALE = 3            # no new evidence for longer than the node's staleness limit
uint8 status

# Share of the rank-weighted neighbour votes won by label, in [0, 1]; 0 when unknown.
float64 confidence

# All classes of the model and their vote shares (same order, shares sum to 1 when known).
string[] class_names
float64[] class_scores

# The leg and contact index of the step that produced this estimate.
string leg
uint32 step_index

# Latest final combined ground-robot stiffness (N/m) and damping (N*s/m) under the robot: median
# over the legs' latest FINAL impedance estimates; NaN when none is known.
float64 stiffness_n_per_m
float64 damping_n_s_per_m

# Identifier of the classifier model (its file's content hash), '' when none.
string model_id
