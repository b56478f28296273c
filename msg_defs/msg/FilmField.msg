# Film fields over both skirt lands after one solver step.
# Grid: n_axial rows (axial position from the skirt top) by n_circumferential columns
# (theta from the thrust axis: the thrust land, then the anti-thrust land).
# Fields are row-major float32 arrays of n_axial * n_circumferential values.
std_msgs/Header header
uint32 cycle
float64 crank_angle_deg
uint32 n_axial
uint32 n_circumferential
float64[] axial_position_m
float64[] theta_rad
float32[] film_thickness_m
float32[] hydrodynamic_pressure_pa
# Fraction of the gap filled with oil (replenishment r/h), 1 = full film, < 1 = cavitated.
float32[] fill_fraction
float32[] contact_pressure_pa
float32[] elastic_deformation_m
