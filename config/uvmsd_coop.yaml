# uvmsd configuration for one vehicle of a cooperating team (paper section IV): two (or more) single-arm
# UVMS carry one object. Each vehicle runs its own uvmsd with this kind of file; the daemons exchange
# their object-twist proposals over LCM (channels COOP_<object>_*) and agree on a common one every
# cycle (README "Cooperation on the vehicles"). This file is vehicle 1 of config/coop_2.yaml; for the
# partner vehicle change agent_id, cooperation.grasp_yaw_deg and cooperation.partners (2, 180, [1]).
# `uvmsd --check-config config/uvmsd_coop.yaml` validates this file, the agent's mission and the vehicle.
# Relative paths resolve against this file's directory. Units: s, Hz, rad, m.
agent_id: 1
mission: agent_coop.yaml            # the agent's controller: JL > MAN > HA > VVD > OBJ > VMM (paper section IV; config/README.md)
# vehicle: vehicle_single.yaml      # thrusters + velocity controller; default: the mission's vehicle file

loop:
  rate_hz: 100                      # control rate (SYNC period of the drives); sustains 1000
  realtime:
    sched_fifo: true                # SCHED_FIFO for the control thread (needs root / CAP_SYS_NICE)
    priority: 80
    lock_memory: true               # mlockall(MCL_CURRENT | MCL_FUTURE)
    cpu: -1                         # pin the control thread to this CPU (-1: no pinning)

clock:
  mode: utc                         # utc: the time base the cooperating vehicles share (see the README) | monotonic | lockstep

lcm:
  url: "udpm://239.255.76.67:7667?ttl=0"
  status_rate_hz: 10                # daemon_status_t
  telemetry_rate_hz: 0              # vehicle_state_t / task_state_t / action_state_t; 0 = every cycle
  publish_tasks: true
  channels:
    supervisor: UVMS_SUPERVISOR     # supervisor_command_t in (also the supervisor heartbeat)
    navigation: UVMS_NAV            # navigation_t in
    status: UVMS_DAEMON_STATUS      # daemon_status_t out
    faults: UVMS_FAULT              # fault_report_t out
    state: UVMS_STATE               # vehicle_state_t out
    tasks: UVMS_TASKS               # task_state_t out
    action: UVMS_ACTION             # action_state_t out
    clock: UVMS_CLOCK               # lockstep_t in (lockstep only)
    clock_ack: UVMS_CLOCK_ACK       # lockstep_t out (lockstep only)

timeouts:
  navigation_s: 0.5                 # no valid navigation for this long -> HOLD
  supervisor_s: 2.0                 # no supervisor message for this long -> HOLD
  startup_s: 15.0                   # drives not operational after this long -> FAULT

supervisor:
  required: true                    # false: a silent supervisor does not hold the vehicle
  auto_run: false                   # true: RUN without waiting for a supervisor RUN command

hold:                               # pose hold (HOLD and FAULT): body velocity reference from the pose error
  position_gain: 0.5                # 1/s
  orientation_gain: 0.5             # 1/s
  max_linear_speed: 0.2             # m/s
  max_angular_speed: 0.2            # rad/s

feedback:                           # plausibility of the measurements
  joint_margin_rad: 0.05            # joint positions beyond the URDF limits by more than this are invalid
  max_position_m: 10000             # navigation position norm
  max_linear_speed: 5.0             # navigation body velocity norms
  max_angular_speed: 5.0
  navigation_max_future_s: 0.05       # a sample stamped later than the daemon's clock + this is rejected
  navigation_max_jump_m: 0.5           # sample farther than this from the last accepted one moved on
  navigation_max_jump_rad: 0.35        #   with its twist: rejected (config/README.md, plausibility)

security:                           # LCM authentication (README "Security model"); uvmsd --insecure: none
  key_file: keys                    # one key per sender id, mode 0600 (`uvmsctl keys generate`); relative
                                    # to this file. uvmsd refuses a key file that group or others can read
  tag_bytes: 16                     # truncated HMAC-SHA256 tag per message, 8..32 bytes
  # state_dir: /var/lib/uvms        # this daemon's boot counter (default: the key file's directory)
  # supervisor_id: 131072           # the only sender of commands (default 0x20000)
  # navigation_id: 65536            # our navigation source (default 0x10000 + agent_id)
  # clock_id: 196608                # the lockstep clock of a simulation (default 0x30000)

operating_area:                     # goals (SET_GOAL, RUN with a goal) outside this world-frame box are
  min: [-100.0, -100.0, -10.0]      # rejected: m, NED (z down); within feedback.max_position_m
  max: [100.0, 100.0, 100.0]

can:
  sdo_timeout_s: 0.05
  reset_communication: true         # NMT reset communication at start, wait for the boot-ups
  boot_wait_s: 1.0
  startup_timeout_s: 5.0
  bus_off: fault                    # CAN bus-off: fault (latched, RESET_FAULTS after the controller restarted)
                                    #   | hold (resumes by itself); both re-check the nodes (NMT, SDO) first
  master_heartbeat:                 # the daemon's CANopen heartbeat (0x700 + node_id) and each drive's
    node_id: 127                    #   consumer heartbeat time 0x1016 on it: a drive that hears none for
    period_ms: 20                   #   drive_timeout_ms (uvmsd died, bus cut) quick-stops on its own
    drive_timeout_ms: 100           #   (EMCY 0x8130; thrusters to 0). node_id 0: off
  arm:
    bus: socketcan:can0             # socketcan:IFACE | udpmc:GROUP:PORT (python-can udp_multicast)
    heartbeat_period_ms: 20
    heartbeat_timeout_s: 0.1
    joints:                         # in the order of the URDF chain; 62832 counts/rev at the output
      - {name: arm_joint1, node_id: 1, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
      - {name: arm_joint2, node_id: 2, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
      - {name: arm_joint3, node_id: 3, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
      - {name: arm_joint4, node_id: 4, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
      - {name: arm_joint5, node_id: 5, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
      - {name: arm_joint6, node_id: 6, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
      - {name: arm_joint7, node_id: 7, counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}
  thrusters:
    bus: socketcan:can0
    heartbeat_period_ms: 20
    heartbeat_timeout_s: 0.1
    velocity_counts_per_rad_s: 9.5492965855   # 0x60FF in rpm
    node_ids: [11, 12, 13, 14, 15, 16, 17, 18]  # in the order of the vehicle file's thrusters

cooperation:                        # the kinematic layer is the cooperative agent (paper eqs. 11-14)
  object: BAR                       # exchange channels COOP_BAR_TWIST[_MU|_EXT], COOP_BAR_SCALE, COOP_BAR_POS
  law: constrained                  # constrained (re-tune under J_t ydot = xdot_c, config/README.md) | paper (eqs. 11-14)
  policy: weighted                  # mean | weighted (mu_i sent as a 7th number) | projected (28 numbers)
  mu0: 1.0e-3                       # mu_i = mu0 + |xdot_ref - xdot_i*|
  output_scaling: true              # one common output scale factor s = min_i s_i
  vehicle_velocity_max: [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]   # |nu| [m/s], |omega| [rad/s] for s_i
  grasp_yaw_deg: 0.0                # this vehicle grasps the object rotated by this about its z axis
  goal: {position: [8.0, 5.0, 1.0], rpy_deg: [30.0, 0.0, 0.0]}   # object goal (default: the mission's)
  partners: [2]                     # the other agents' ids
  exchange_timeout_s: 0.5           # a partner silent this long -> fade out into the object hold
  fade_time_s: 1.0                  # fade out / fade in duration (the actions' transition bell)
  agreement_delay: 1                # the common velocity of cycle k combines every agent's proposal of k - 1
  position_period_s: 1.0            # own vehicle position to the partners (vehicle-distance task)
  position_timeout_s: 5.0           # an older partner position is not used
  estimate_period_s: 1.0            # own object-pose estimate to the partners (shared estimate; 0: off)
  estimate_time_constant_s: 2.0     # convergence of the correction towards the team's mean estimate
  # link:                           # over a slow link instead of LCM every cycle (README "Cooperation over a
  #   profile: acoustic             #   real link"): the delayed exchange of signed compact packets timed for
  #   url: "udpm://239.255.77.10:7668?ttl=0"   # this profile (replaces agreement_delay), on the modem's
  #                                 #   LCM network (default lcm.url); any profile number may be overridden
