# The Twil differential-drive base of the thesis (robots/twil.urdf, make_twil_urdf.py).
name: twil
urdf: twil.urdf
groups:
  twil:
    kind: diff_drive
    wheels: [twil_wheel_right_joint, twil_wheel_left_joint]
    # the single rear castor is jointed (swivel, then its wheel): it rolls on the floor
    casters: [twil_castor_wheel_link]
    passive: [twil_castor_swivel_joint, twil_castor_wheel_joint]
