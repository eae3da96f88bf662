# The adaptive loop (thesis Fig. 75): identification -> gate -> set_parameters of the base controller.
# Read by services.ident (--config, section ident) and services.adapt (--config, section adapt).

ident:
  # TwilIdentifier convergence test (mobman.ident.estimator.ConvergenceConfig): every `window`
  # updates, relative change < max_relative_change and sqrt(sigma^2 P_ii)/s_i < max_relative_std,
  # s_i = max(|theta_i|, scale_floor_i). K5 and K6 of the Twil are small (K5 ~ 1e-3): their
  # floors say which absolute error is harmless (0.05 x omega^2 ~ 1 rad^2/s^2 = 0.05 m/s^2).
  convergence:
    window: 500
    max_relative_change: 0.02
    max_relative_std: 0.03
    scale_floor: [0.05, 0.05, 0.0, 0.0]

adapt:
  # mobman.ident.adaptation.AdaptConfig
  parameters: [K5, K6, K7, K8]
  require_converged: true
  max_relative_std: 0.03
  scale_floor: {K5: 0.05, K6: 0.05}
  stable_estimates: 5
  max_relative_change: 0.02
  min_relative_update: 0.02
