# skirt_ros parameters, in the ROS 2 params-file format.
#   node:   --ros-args --params-file config/skirt.yaml [-p key:=value]
#   CLI:    skirt sim --config config/skirt.yaml [--set key=value]
# "/**" holds what every node shares (engine geometry, pressure model); each
# node's own section is merged over it, exactly as rcl does.
# Sources: [T2] Kellaci et al. 2010, Table 2; [ours] our documented default
# (see docs/MODEL_CHOICES.md for the reasoning behind each one).
/**:
  ros__parameters:
    engine:
      bore_m: 0.083                 # [T2] piston diameter D
      crank_radius_m: 0.0418        # [T2] r
      conrod_length_m: 0.133        # [T2] l
      pin_offset_m: 0.001           # [T2] C_p, positive towards the thrust side
      cg_offset_m: 0.002            # [T2] C_g
      compression_ratio: 9.5        # [ours]
      crankcase_pressure_pa: 101325.0   # [ours]
      speed_rpm: 1000.0             # [T2] default engine speed for sim / virtual engine
    pressure_model:                 # single-zone cylinder pressure, Wiebe heat release [ours]
      # defaults: full load, IMEP 1.11 MPa, peak 5.65 MPa at 374.0 deg (docs/MODEL_CHOICES.md)
      intake_pressure_pa: 100000.0  # intake stroke and start of compression (near full load)
      exhaust_pressure_pa: 110000.0 # exhaust stroke
      intake_temperature_k: 320.0   # charge temperature at 180 deg (gas temperature output)
      polytropic_index: 1.33        # n of compression/expansion, also the first-law gamma
      combustion_start_deg: 340.0
      combustion_duration_deg: 50.0
      wiebe_a: 5.0
      wiebe_m: 2.0
      heat_release_j: 1000.0        # heat released into the gas per cycle (full load)
skirt_solver:
  ros__parameters:
    piston:
      skirt_length_m: 0.0338        # [T2] L
      skirt_angle_deg: 52.5         # [T2, read] theta_s = 90 - 37.5: half arc of each land
      radial_clearance_m: 20.5e-6   # [T2] c
      pin_to_skirt_top_m: 0.0125    # [T2] a
      cg_to_skirt_top_m: 0.0015     # [T2] b
      mass_kg: 0.295                # [T2] m_p
      pin_mass_kg: 0.09             # [T2] m_a
      rotary_inertia_kg_m2: 3.0e-4  # [ours] I_p
      profile:
        kind: parabola              # parabola | table
        min_position_frac: 0.6      # [ours] minimum of the barrel at 60 % of L
        rise_m: 20.0e-6             # [ours] rise at the farther skirt end (range 8-25 um)
        table_axial_position_m: [0.0]   # used when kind = table
        table_profile_m: [0.0]
    oil:
      name: SAE-30                  # SAE-20 | SAE-30 | SAE-50 (config/oils.yaml) | custom
      # used when name = custom: a datasheet oil, fitted to Vogel
      density_kg_m3: 850.0
      kinematic_viscosity_40c_cst: 100.0
      kinematic_viscosity_100c_cst: 11.0
      hths_viscosity_150c_mpa_s: 0.0    # HTHS (150 degC, 1e6 1/s) of a multigrade; 0 = Newtonian
      # the oil over the film (docs/RHEOLOGY.md)
      shear_thinning: true          # Cross shear thinning of an oil with an HTHS viscosity
      cross_viscosity_ratio: 0.5    # [ours] mu_inf / mu_0, ~ base oil / multigrade (0.3-0.9)
      cross_exponent: 0.6666666666666666  # [Cross 1965] m = 2/3 (0.5-1 for VI-improved oils)
      cross_temperature_shift: 1.0  # [ours] gamma_c ~ 1 / mu_0 (time-temperature superposition)
      pressure_viscosity_coefficient_1_pa: 0.0  # Roelands alpha; 0 = off (1-2.5e-8 mineral oils)
    thermal:
      liner_temperature_tdc_c: 120.0   # [ours] T_TDC at 1000 rpm; SAE-30 viscosity varies x2.07 TDC-BDC
      liner_temperature_bdc_c: 92.0    # [ours] T_BDC, near the coolant temperature
    contact:
      model: zhu_cheng              # zhu_cheng (P_c = 5.464e13 delta^1.0552) | general | greenwood_tripp
      wave_height_m: 3.5e-6         # [T2] Omega
      wave_length_m: 1.0e-3         # [ours] L_w, general correlation only (fit to Zhu-Cheng)
      composite_modulus_pa: 1.0e11  # [ours] E', general correlation only
      roughness_m: 0.5e-6           # [ours] sigma, greenwood_tripp and patir_cheng (docs/RHEOLOGY.md)
      asperity_radius_m: 5.0e-4     # [lit] beta: sigma / beta = 1e-3 (ring-liner values)
      asperity_density_m2: 1.6e8    # [lit] eta: sigma beta eta = 0.04 (ring-liner values)
      reduced_modulus_pa: 4.7e10    # [ours] E*: aluminium skirt on a cast-iron bore
      f52: exact                    # F_5/2: closed form | fit (Hu et al. 1994)
      boundary_friction_coefficient: 0.15   # [T2] C_f
    reynolds:
      flow_factors: none            # none (smooth) | patir_cheng (docs/RHEOLOGY.md), H = h / contact.roughness_m
      surface_pattern_gamma: 1.0    # [ours] Peklenik gamma: 1 isotropic (1/9 .. 9, Patir-Cheng's patterns)
      skirt_roughness_variance_ratio: 0.5   # [ours] (sigma_skirt / sigma)^2: 0.5 equal roughness, no shear flow
    grid:
      n_circumferential: 8          # nodes per land, theta direction (see docs/SOLVER.md)
      n_axial: 30                   # nodes along the skirt
    solver:
      step_deg: 5.0                 # crank step of the published cadence
      superposition_steps: true     # a small step settled by superposition skips a land solve
      substeps: 1                   # solver sub-steps inside one step (outside the firing window)
      firing_substeps: 3            # sub-steps in the firing window: 1.67 deg, see docs/SOLVER.md
      firing_window_deg: [350.0, 450.0]   # crank-angle window of the firing sub-steps
      time_error_tolerance: 0.0     # step error estimate / clearance to halve a step (0 = off)
      max_iterations: 30
      pressure_tolerance: 1.0e-4    # superposition steps only (see the parameter description)
      eccentricity_tolerance: 1.0e-4    # |de| per Newton step, relative to the clearance
      periodic_tolerance: 1.0e-3    # cycle-to-cycle change of e, relative to c
      max_cycles: 12
    elastic:
      enabled: true                 # [paper] eqs. 9-10, step 3 of its procedure; --rigid = off
      youngs_modulus_pa: 7.0e10
      poisson_ratio: 0.33
      wall_thickness_m: 0.004
      matrix_path: ""
      rank: 0                       # 0 = dense compliance
      cache_dir: ""
      modal_error: 1.0e-2           # eigenmodes kept: 2-norm error bound (docs/ELASTIC.md)
      load_modes: 16                # N POD load modes; 0 = eigenmodes (docs/ELASTIC.md)
      load_basis_speeds_rpm: [1000.0, 3000.0, 6000.0]   # speeds that train the load modes
      load_basis_case: reference    # train on this design at the reference oil and load
virtual_engine:
  ros__parameters:
    resolution_deg: 1.0
    rate_factor: 1.0
