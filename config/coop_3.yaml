# Three I-AUVs carrying one rigid object (the N-agent generalisation of the paper's section IV):
# goal (8, 5, 1) m with the object rotated 30 deg about X, T = 150 s, dt = 0.01 s.
# Each agent runs config/agent_coop.yaml (JL > MAN > HA > VVD > OBJ > VMM > damping, the law below)
# with its own model and its own object-pose estimate, and exchanges only encoded LCM messages.
agent_config: agent_coop.yaml
object: BAR                  # exchange channels COOP_BAR_TWIST[_MU|_EXT], COOP_BAR_SCALE
policy: weighted             # mean (paper, 6 numbers) | weighted (mu sent as a 7th) | projected (28)
mu0: 1.0e-3                  # mu_i = mu0 + |xdot_ref - xdot_i*|
mu_length_m: 0.0             # 0: plain 2-norm in mu; L > 0: diag(1,1,1,L,L,L)
# The cooperative law (cpp/include/uvms/coop/agent.hpp Law; config/README.md says why this one):
# paper = proposal from the SECOND_RUN (paper eqs. 11-12), re-tune qdot = rho + P xdot_c (eqs. 13-14);
# constrained = proposal J_t ydot of the agent's one-run iCAT solve, re-tune by a second iCAT solve with
# J_t ydot = xdot_c on top of the agent's own hierarchy (config/README.md).
law: constrained
output_scaling: true         # one common output scale factor s = min_i s_i (8.5)
# Partner vehicle positions for the vehicle-distance task travel as coop_position_t (46 B) every
# position_period and are used while younger than position_timeout (no oracle; config/README.md).
# Every cycle here: at 1 s the position (held, or extrapolated from the last two) steps when the next
# message arrives, and so do the VVD reference and the command, whatever dt (check 21 fails,
# config/README.md). Between messages the agent extrapolates from the last two (one cycle here).
position_period: 0.01        # s
position_timeout: 5.0        # s
# A partner silent longer than exchange_timeout: fade out over transition_time into the object hold.
exchange_timeout: 0.5        # s
transition_time: 1.0         # s
# Shared object estimate (README "Cooperation over a real link"): each agent sends its own estimate of the
# object pose (navigation + forward kinematics, coop_estimate_t, 70 B) every estimate_period and moves a
# correction of its estimate towards the mean of everybody's with this time constant, so the agents steer
# one estimate and stop fighting over their navigation errors. estimate_period 0: not shared.
estimate_period: 1.0         # s
estimate_time_constant: 2.0  # s
# Over a link slower or later than the control cycle (link below) the agents run the delayed exchange:
# the common velocity of slot k combines every agent's newest sent proposal of a slot <= k - d (d covers
# the link's delay), so all agents apply the same numbers. true: each carried forward by the change of
# the own object reference since (predicted partner proposals; measured worse, config/README.md).
predict_partners: false
# A partner silent for this many of its message intervals (+ the link's delay) fades the agents out
# into the object hold; never less than exchange_timeout.
exchange_timeout_intervals: 4.0
# Delayed exchange: on information older than this (the link's agreement delay + message interval) the
# team's common velocity is scaled by delay_tolerance_s / that age, so the delayed loop stays damped
# (config/README.md).
delay_tolerance_s: 1.0
# The object is rigid and the grasps are stiff (the paper's closed chain): after every step the
# vehicles are placed so that every arm holds the one object, as in the hardware-in-the-loop fleet.
# false: each agent integrates its own kinematics and the grasp frames drift apart (a few mm).
rigid_object: true
vehicle_velocity_max: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]   # |nu| [m/s], |omega| [rad/s] for s_i
dt: 0.01
duration: 150.0
object_start: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}
goal: {position: [8.0, 5.0, 1.0], rpy_deg: [30.0, 0.0, 0.0]}
goal_tolerance_m: 0.01
goal_tolerance_rad: 0.01
# The inter-vehicle link (config/README.md, "Inter-vehicle link"): type memq is LCM memq:// in this
# process, every message in the same cycle (the paper). type model is the link model: a profile
# (ideal | tether | optical | acoustic | acoustic-slow) gives the defaults, and any of rate_hz,
# bitrate_bps, latency_s, jitter_s, loss, burst, tdma, seed overrides one, e.g.
#   link: {profile: acoustic, loss: 0.1, seed: 3}
link:
  type: memq
# Agent i grasps the object rotated by grasp_yaw_deg about the object z axis; its vehicle starts
# where its arm at the nominal posture q0 holds that grasp (three vehicles 120 deg apart; with
# 0/120/240 deg agent 1's wrist hits its joint limits rolling the object about X and the run is slower).
agents:
  - {id: 1, grasp_yaw_deg: 90.0, nav_position_bias_m: [0.003, -0.002, 0.001]}
  - {id: 2, grasp_yaw_deg: 210.0, nav_position_bias_m: [-0.002, 0.003, -0.001]}
  - {id: 3, grasp_yaw_deg: 330.0, nav_position_bias_m: [0.001, 0.001, 0.002]}
