# The base's inertial parameters on twil_wam with the arm moving (#18): services.ident --estimator
# base -> gate -> set_parameters of the base controller's scheduled K(q_arm) (twil_backstepping)
# with chassis_mass_kg and chassis_inertia_kgm2 (the chassis = the whole-body model's root body).
# Read by services.adapt (--config, section adapt).

adapt:
  # mobman.ident.adaptation.AdaptConfig; scales: the values themselves.
  parameters: [chassis_mass_kg, chassis_inertia_kgm2]
  require_converged: true
  max_relative_std: 0.02
  stable_estimates: 3
  max_relative_change: 0.01
  min_relative_update: 0.005
