# The payload at the WAM's tool (#18): services.ident --estimator payload -> gate -> set_parameters
# of the arm's computed torque (wam_trajectory) and, on twil_wam, of the base controller's
# scheduled K(q_arm) (twil_backstepping), both with payload_mass_kg and payload_com_in_tool_m.
# Read by services.adapt (--config, section adapt).

adapt:
  # mobman.ident.adaptation.AdaptConfig. Scales: the mass itself; the COM's components are near
  # zero, so their scale is floored at 0.2 m (0.005 x 0.2 m = 1 mm of spread, 0.01 x 0.2 m = 2 mm
  # of standard deviation). A new push once the estimate moved 0.001 x 0.2 m = 0.2 mm (0.1 % of
  # the mass): at 0.005 (1 mm) the model pushed last on twil_wam was 0.8 mm off, which left the
  # wrist 2.6 mrad off (7.6x the known payload's tracking error).
  parameters:
    [payload_mass_kg, payload_com_x_in_tool_m, payload_com_y_in_tool_m, payload_com_z_in_tool_m]
  require_converged: true
  max_relative_std: 0.01
  scale_floor:
    {payload_com_x_in_tool_m: 0.2, payload_com_y_in_tool_m: 0.2, payload_com_z_in_tool_m: 0.2}
  stable_estimates: 3
  max_relative_change: 0.005
  min_relative_update: 0.001
