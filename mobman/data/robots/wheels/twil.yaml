# Twil (thesis Table 2): class (2,0). Frame {Xc, Yc} at the centre of the wheel axle.
# Values as in robots/make_twil_urdf.py (b from Fig. 25; r, c, d3 ASSUMED).
wheels:
  - {kind: fixed, name: right, alpha_deg: -90, l_m: 0.161, beta_deg: 180, radius_m: 0.1}
  - {kind: fixed, name: left, alpha_deg: 90, l_m: 0.161, beta_deg: 0, radius_m: 0.1}
  - {kind: castor, name: castor, alpha_deg: 180, l_m: 0.22, beta_deg: 90, d_m: 0.04, radius_m: 0.04}
