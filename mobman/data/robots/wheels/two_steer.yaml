# Two independent centred steerable wheels (front and back) plus a castor: class (1,2).
wheels:
  - {kind: centred, name: front, alpha_deg: 0, l_m: 0.3, beta_deg: 110, radius_m: 0.08}
  - {kind: centred, name: back, alpha_deg: 180, l_m: 0.3, beta_deg: 50, radius_m: 0.08}
  - {kind: castor, name: castor, alpha_deg: 90, l_m: 0.2, beta_deg: 0, d_m: 0.03, radius_m: 0.04}
