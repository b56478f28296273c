# Summary of one completed engine cycle (720 deg).
std_msgs/Header header
uint32 cycle
float64 speed_rpm
# Friction mean effective pressure [Pa], positive = loss.
float64 fmep_pa
# Friction work over the cycle [J], positive = loss.
float64 friction_work_j
float64 mean_power_loss_w
float64 min_moft_m
float64 min_moft_crank_angle_deg
float64 max_hydrodynamic_pressure_pa
float64 max_contact_pressure_pa
# Largest change of the eccentricities from the previous cycle, relative to the clearance [-].
float64 periodic_residual
bool periodic
# Solver steps summarised in this cycle. A whole cycle has 720 / solver.step_deg (144);
# fewer when the run started mid-cycle or steps were dropped (falling behind, lost input).
uint32 n_steps
# True when the cycle holds every step of a whole 720 deg cycle; the figures of a partial
# cycle (fmep_pa, friction_work_j, ...) are not comparable with those of a whole one.
bool complete
