# Named feature vector of one step (FROG-I paper, eqs. 15-18), computed over a window of fixed
# duration that opens at the touchdown of the moving leg and covers its colliding and stance
# phases. Published on step_features when the window closes. Reliable, depth 10.

# stamp: message time at which the window closed. frame_id: '' (whole body).
std_msgs/Header header

# The moving leg whose touchdown opened the window, and its contact index.
string leg
uint32 step_index

# Message times of the window's first and last samples.
builtin_interfaces/Time window_start
builtin_interfaces/Time window_end

# Feature names, '<group>_<signal>_<statistic>', group one of 'force' (per foot), 'error' and
# 'current' (per joint), 'impedance' (optional, per leg). Example: 'force_rf_mean',
# 'error_lh_knee_count_above', 'current_rf_hip_std'. Same order in every message of a run.
string[] names

# Feature values, same length and order as names. Units: forces in the force-signal unit of the
# extractor (volt for a FSR, see its parameters), position errors in degrees, currents in amperes,
# counts as plain numbers, impedance in N/m and N*s/m.
float64[] values

# Number of samples that fell in the window, per signal kind (force, joint).
uint32 force_sample_count
uint32 joint_sample_count
