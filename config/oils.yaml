# Vogel oils of Kellaci et al. 2010, Table 1: mu = rho * a0 * exp(theta1 / (theta2 + T)), T in degC.
SAE-20: {density_kg_m3: 832.0, vogel_a0_cst: 0.0580, vogel_theta1_c: 1028.0, vogel_theta2_c: 108.0}
SAE-30: {density_kg_m3: 839.0, vogel_a0_cst: 0.0274, vogel_theta1_c: 1361.0, vogel_theta2_c: 123.3}
SAE-50: {density_kg_m3: 852.0, vogel_a0_cst: 0.0223, vogel_theta1_c: 1518.0, vogel_theta2_c: 122.6}
