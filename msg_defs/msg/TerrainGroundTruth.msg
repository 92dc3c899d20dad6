# Ground truth from a simulator, on ground_truth/terrain (latched), for evaluation only: no
# estimator subscribes to it.

# stamp: message time since which this ground applies.
std_msgs/Header header

# Ground or substrate name: 'rigid', 'box', 'sand', 'rocks' (HADE) or 'ESBR', 'PS1'..'PS4' (FROG-I).
string label

# Theoretical combined robot-ground stiffness (N/m) and damping (N*s/m); NaN where not defined
# (nonlinear grounds).
float64 stiffness_n_per_m
float64 damping_n_s_per_m

# Substrate parameters of the FROG-I paper, Tab. 1 (NaN where not used): compliance c, m/N;
# Hunt-Crossley damping lambda, N*s/m^2; kinetic, viscous and static friction coefficients.
float64 compliance_m_per_n
float64 hunt_crossley_damping
float64 mu_kinetic
float64 mu_viscous
float64 mu_static
