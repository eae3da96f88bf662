# Car-like (Ackermann): fixed rear axle (frame at its centre) and two front centred steerable
# wheels whose steering is coordinated (both normal to the line to the ICR at (0, 1.5) m):
# class (1,1). Wheelbase 0.5 m, track 0.6 m rear / 0.4 m front.
wheels:
  - {kind: fixed, name: rear_right, alpha_deg: -90, l_m: 0.3, beta_deg: 180, radius_m: 0.1}
  - {kind: fixed, name: rear_left, alpha_deg: 90, l_m: 0.3, beta_deg: 0, radius_m: 0.1}
  - {kind: centred, name: front_right, alpha_rad: -0.3805063771123649, l_m: 0.5385164807134504, beta_rad: 2.237354145624122, radius_m: 0.1}
  - {kind: centred, name: front_left, alpha_rad: 0.3805063771123649, l_m: 0.5385164807134504, beta_rad: 1.5574637835005951, radius_m: 0.1}
