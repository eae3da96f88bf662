# Three Swedish (omni) wheels at 120 deg, rollers at gamma = 0: class (3,0), omnidirectional.
wheels:
  - {kind: swedish, name: w1, alpha_deg: 0, l_m: 0.2, beta_deg: 0, gamma_deg: 0, radius_m: 0.05}
  - {kind: swedish, name: w2, alpha_deg: 120, l_m: 0.2, beta_deg: 0, gamma_deg: 0, radius_m: 0.05}
  - {kind: swedish, name: w3, alpha_deg: 240, l_m: 0.2, beta_deg: 0, gamma_deg: 0, radius_m: 0.05}
