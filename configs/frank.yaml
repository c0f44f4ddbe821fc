# FRANK, Table I of the paper (SI units). Names follow ../shared/spec/model.md.
L0: 0.543          # natural leg length (hard stop) [m]
m_s: 7.59          # sprung (body) mass [kg]
m_l: 0.548         # unsprung (leg) mass [kg]
m_e: 7.11          # effective reflected actuator mass [kg]
J_l: 0.015         # leg inertia about its own centre of mass [kg m^2]
k: 2389.0          # main spring constant [N/m]
c_main: 0.002      # main spring preload [m]
k_p: 245.18        # tension spring constant [N/m]
c_tension: 0.114   # tension spring preload [m]
K_t: 0.0369        # motor torque constant [N m/A]
N: 66              # hip gear ratio
gamma: 59.1        # SEA actuator constant [N/A]
b1: 1.74           # SEA viscous friction [N s/m]
f1: 0.91           # SEA Coulomb friction [N]
b2: 1.08           # leg viscous friction [N s/m]
f2: 0.53           # leg Coulomb friction [N]
b3: 1.16           # hip viscous friction [N m s/rad]
L_B: 2.12          # boom length [m]
m_B: 1.15          # boom mass [kg]
u_max: 15.0        # current limit, both motors [A]
# Not in Table I (documented defaults, docs/model.md)
g: 9.81            # [m/s^2]
d_l: 0.2715        # leg centre of mass from the foot, L0/2 [m]
mu: 0.01           # Coulomb friction smoothing [m/s]
boom: true         # boom adds m_B/3 inertia and m_B*g/2 weight at the hip
boom_model: effective  # effective: M_h, W_h at a planar hip (spec, paper); geometric: the hip on the boom's sphere (docs/model.md)
La_min: -0.03      # SEA travel limits [m]
La_max: 0.12
La_speed_max: 0.5  # SEA maximum speed for the planners' actuator profile [m/s]
ground_mu: 0.8     # ground friction coefficient: slip warnings, and the MuJoCo plant's friction
y_pivot: 0.50      # boom pitch axis above the floor [m] (not in Table I; docs/model.md)
