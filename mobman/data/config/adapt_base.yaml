# The base's inertial parameters on twil_wam with the arm moving (#18): services.ident --estimator
# base -> gate -> set_parameters of the base controller's scheduled K(q_arm) (twil_backstepping)
# with chassis_mass_kg and chassis_inertia_kgm2 (the chassis = the whole-body model's root body).
# Read by services.adapt (--config, section adapt).

adapt:
  # mobman.ident.adaptation.AdaptConfig; scales: the values themselves. Std bar 3 %: measured on
  # adaptive --world twil_wam, the yaw inertia's sqrt(sigma^2 P) stayed at 2.1 % through the
  # approach (the mass's 0.14 %), so at 2 % nothing was pushed; at 3 % the push came 1.8 s into it
  # (20.55 kg / 0.556 kg m2 against 20.60 / 0.534).
  parameters: [chassis_mass_kg, chassis_inertia_kgm2]
  require_converged: true
  max_relative_std: 0.03
  stable_estimates: 3
  max_relative_change: 0.01
  min_relative_update: 0.005
