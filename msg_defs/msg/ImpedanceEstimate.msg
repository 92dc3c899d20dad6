# Combined ground-robot impedance under one leg, F = k * delta + b * d(delta)/dt (HADE paper,
# eq. 1), identified by recursive least squares while the foot is in contact. Published on
# <leg>/impedance at the identification rate during contact (status IDENTIFYING) and once at
# lift-off (status FINAL, REJECTED or UNRELIABLE), or TRUNCATED when the data ends first.
# Reliable, depth 10.

# stamp: message time of the last sample used. frame_id: '<leg>_foot'.
std_msgs/Header header

# Leg name, e.g. 'hade', 'rf'.
string leg

# Contact index, equal to ContactState.step_index of the same contact.
uint32 step_index

uint8 STATUS_IDENTIFYING = 0  # provisional, during contact
uint8 STATUS_FINAL = 1        # final estimate of the contact, published at lift-off
uint8 STATUS_REJECTED = 2     # contact ended without a usable estimate (see reason)
uint8 STATUS_TRUNCATED = 3    # data ended (or the source restarted) before lift-off: the
                              # estimate of the part seen (see reason)
uint8 STATUS_UNRELIABLE = 4   # an estimate that failed a check (saturated force, stuck
                              # displacement, fit error, k <= 0, b < 0, unknown std; see reason):
                              # never converged, never to be used as the ground's impedance
uint8 status

# Why an estimate was rejected, truncated or is unreliable, e.g. 'contact too short',
# 'force saturated at 30 N (...)'; on a FINAL one what it bridged ('input gaps bridged: ...');
# '' when fine.
string reason

# Stiffness k, N/m, and damping b, N*s/m, of the combined robot-ground system. NaN when unknown.
float64 stiffness_n_per_m
float64 damping_n_s_per_m

# One-sigma uncertainty of k and b, from the RLS covariance scaled by the residual variance
# (first-order propagation from the identified parameter vector). NaN when unknown.
float64 stiffness_std_n_per_m
float64 damping_std_n_s_per_m

# Normalized modelling error of the HADE paper, eq. (18): sum(residual^2) / sum(output^2), over
# the contact so far. Dimensionless, >= 0.
float64 normalized_error

# True once the estimate entered the convergence band and stayed in it; never while a check
# fails (then reason says which).
bool converged

# Time from touchdown to convergence, s. NaN while not converged.
float64 convergence_time_s

# Samples used by the identification so far (at the identification rate).
uint32 sample_count

# Message time of the touchdown of this contact, and contact duration so far, s.
builtin_interfaces/Time touchdown_stamp
float64 contact_duration_s

# Regression form used: 'displacement' (eqs. 5-7, default), 'force' (eq. 9), 'velocity' (eq. 11).
string model_form
