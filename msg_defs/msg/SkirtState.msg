# Piston-skirt lubrication state after one solver step (SI units throughout).
std_msgs/Header header
uint32 cycle
float64 crank_angle_deg
float64 speed_rpm
float64 cylinder_pressure_pa
# Piston speed dx/dt [m/s], x positive down the bore (away from TDC).
float64 piston_speed_m_s
# Axial friction force on the piston [N], positive in +x; it opposes the sliding.
float64 friction_force_n
float64 hydrodynamic_friction_force_n
float64 contact_friction_force_n
# Friction power loss [W], reported as a positive loss.
float64 power_loss_w
# Minimum oil film thickness over both lands [m].
float64 moft_m
float64 max_hydrodynamic_pressure_pa
float64 max_contact_pressure_pa
# Normal load carried by asperity (waviness) contact [N].
float64 contact_load_n
# Lateral force of the con-rod on the piston [N], positive towards the thrust side.
float64 side_force_n
# Lateral displacement of the piston axis at the skirt top / bottom [m], positive towards thrust.
float64 eccentricity_top_m
float64 eccentricity_bottom_m
# Tilt (e_bottom - e_top) / L [rad].
float64 tilt_rad
float64 oil_temperature_c
float64 viscosity_pa_s
# Stribeck coordinate mu*U/w [-], w = normal load per unit area.
float64 stribeck_number
# Effective friction coefficient |F_f| / normal load [-].
float64 friction_coefficient
# Fraction of the land area that is cavitated (fill fraction < 1) [-].
float64 cavitated_area_fraction
uint32 solver_iterations
float64 solver_time_s
bool converged
# Why the step failed ('' when converged): the solver went back to its last physical state
# and these figures are that state's, not a solution at this crank angle.
string failure_reason
# The step used the last good cylinder pressure: none arrived within pressure_timeout_s.
bool pressure_stale
