# One centred steerable wheel in front plus two castors at the back: class (2,1).
wheels:
  - {kind: centred, name: steer, alpha_deg: 0, l_m: 0.3, beta_deg: 120, radius_m: 0.08}
  - {kind: castor, name: castor_r, alpha_deg: -150, l_m: 0.25, beta_deg: 60, d_m: 0.03, radius_m: 0.04}
  - {kind: castor, name: castor_l, alpha_deg: 150, l_m: 0.25, beta_deg: 120, d_m: 0.03, radius_m: 0.04}
