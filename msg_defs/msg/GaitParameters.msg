# Gait set-points adapted to the ground, on gait/parameters. Latched: RELIABLE + TRANSIENT_LOCAL
# + KEEP_LAST depth 1. A gait controller applies them at the next step of each leg. Angles follow
# the FROG-I paper, Fig. 7: hip angle between the vertical and the thigh, knee angle between the
# thigh and the shank, touchdown angle between the shank and the vertical; all in radians.

# stamp: message time of the newest evidence used.
std_msgs/Header header

uint8 MODE_ADAPTED = 0       # set-points adapted to the current estimates
uint8 MODE_SAFE_DEFAULT = 1  # estimates missing, stale, invalid or of low confidence
uint8 mode

# Why the adapter is in this mode ('' when adapted), e.g. 'terrain estimate stale (3.1 s)'.
string reason

# Substrate label the parameters were adapted to ('unknown' in safe default).
string substrate

# Position of the ground on the paper's scale, 0 = firm, grippy (ESBR) .. 1 = soft, damped,
# slippery (PS4); interpolated from the estimated compliance and friction.
float64 softness_index

float64 touchdown_angle_rad     # shank to vertical at touchdown
float64 hip_initial_angle_rad   # initial hip angle of the swing
float64 knee_initial_angle_rad  # initial knee angle of the swing
float64 lift_rate_m_per_s       # vertical foot speed while lifting up
float64 drop_rate_m_per_s       # vertical foot speed while dropping down
float64 lift_height_m           # vertical lift distance of the foot

# Leg stiffness set-points that keep the total leg-ground stiffness at the target (springs in
# series, HADE paper: 1/K_total = 1/k_leg + 1/k_ground), clamped to what each leg can do.
float64 target_total_stiffness_n_per_m
string[] legs
float64[] leg_stiffness_n_per_m       # set-point per leg, same order as legs
float64[] ground_stiffness_n_per_m    # ground stiffness used per leg, NaN when unknown
