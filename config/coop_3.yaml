# Three I-AUVs carrying one rigid object (the N-agent generalisation of algorithm.md 8):
# goal (8, 5, 1) m with the object rotated 30 deg about X, T = 150 s, dt = 0.01 s.
# Each agent runs config/agent_coop.yaml (JL > MAN > HA > VVD > OBJ > VMM > damping, two-run scheme)
# with its own model and its own object-pose estimate, and exchanges only encoded LCM messages.
agent_config: agent_coop.yaml
object: BAR                  # exchange channels COOP_BAR_TWIST[_MU|_EXT], COOP_BAR_SCALE
policy: weighted             # mean (paper, 6 numbers) | weighted (mu sent as a 7th) | projected (28)
mu0: 1.0e-3                  # mu_i = mu0 + |xdot_ref - xdot_i*|
mu_length_m: 0.0             # 0: plain 2-norm in mu; L > 0: diag(1,1,1,L,L,L)
# How each agent computes its optimum xdot_i*: one_run = the object twist of its own one-run iCAT
# solution (equals the paper's second run when activations are 0/1, check 13); two_run = the paper's
# SECOND_RUN (algorithm.md 7; two_run.cpp checked line by line against the pseudo-code, no bug). Both
# re-tune with the FIRST_RUN map qdot = rho + P xdot_c. Why two_run stalls here (config/README.md,
# "Cooperative scenarios"): with vehicle-motion minimality the vehicles move only when a safety task
# pushes them, so the transport ends with safety rows still in their bands (2 vehicles at 150 s: HA
# a = 0.25/0.18, VVD 0.16, MAN 0.29/0.26, JL q6 0.08; 3 vehicles: JL 0.34, HA 0.47). A row that is
# partially active in the first run keeps J~ = J_k(M + Nq P) != 0 and r~ ~ (1 - a^2) xref_k, so the
# second run pursues it again in the 6-D xdot space, against OBJ (2 vehicles: HA and VVD move agent 1's
# xdot* 2.7e-3 and 0.9e-3 away from xref; MAN adds nothing). Measured with two_run at 150 s: 2 vehicles
# weighted/projected 8.7 mm, mean 10.4 mm / 11.9 mrad; 3 vehicles weighted/projected 37 mm, mean
# 4.7 mm / 9.6 mrad; grasp yaws and start depth do not cure it. Shipped default: one_run
# (2 vehicles 2.1 mm / 2.1 mrad).
optimum: one_run
output_scaling: true         # one common output scale factor s = min_i s_i (8.5)
vehicle_velocity_max: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]   # |nu| [m/s], |omega| [rad/s] for s_i
dt: 0.01
duration: 150.0
object_start: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
goal: {position: [8.0, 5.0, 1.0], rpy_deg: [30.0, 0.0, 0.0]}
goal_tolerance_m: 0.01
goal_tolerance_rad: 0.01
link:
  type: memq                 # memq: LCM memq:// in this process | acoustic: simulated channel
  latency_s: 0.0             # acoustic only
  bitrate_bps: 0.0           # acoustic only, 0 = unlimited
  loss_probability: 0.0      # acoustic only
  seed: 1                    # acoustic only
# Agent i grasps the object rotated by grasp_yaw_deg about the object z axis; its vehicle starts
# where its arm at the nominal posture q0 holds that grasp (three vehicles 120 deg apart; with
# 0/120/240 deg agent 1's wrist hits its joint limits rolling the object about X and the run is slower).
agents:
  - {id: 1, grasp_yaw_deg: 90.0}
  - {id: 2, grasp_yaw_deg: 210.0}
  - {id: 3, grasp_yaw_deg: 330.0}
