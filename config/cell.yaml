# The cells cellctl talks to: `cellctl --target NAME ...` (cellctl.config reads this file).
#
# default_target: the target used when neither --target nor --ads is given (optional; without it
#   the default is `sim`).
# targets: NAME -> fields. A real cell (a CX5130 running the plc/ program) needs
#   net_id        AMS NetId of the PLC (TwinCAT: SYSTEM > Routes > "AMS NetId"), 6 numbers 0..255
#   host          its IP address (or host name) on the machine network
#   port          ADS/TCP port (optional, default 48898)
#   local_net_id  AMS NetId of this PC (optional; default: its IP address + .1.1); the CX5130
#                 needs a route to it (TwinCAT: SYSTEM > Routes > Add Route)
#   servo_lag_s   the drives' velocity lag tau from commissioning [s] (`cellctl commission
#                 servo-lag` measures it and writes it here on confirmation)
#   stiffness_range_n_per_m  [min, max]: the contact stiffness of the workpieces this cell
#                 machines (`cellctl commission stiffness` or `cellctl stiffness fit` measure one) [N/m]
#   delay_cycles  the drives' transport delay in PLC cycles (optional, default 1)
#   preset        the parameter preset `cellctl pass` commits unless --preset names another
#                 (optional; without it the pass uses the PLC's active block)
#   servo_lag_s, stiffness_range_n_per_m and delay_cycles feed the stability pre-check of
#   `cellctl params`: a parameter block is refused if its contact loop is unstable anywhere in
#   the stiffness range with this servo, and flagged if it is poorly damped.
# `sim` is built in: it starts the simulated cell (`python -m fakes serve`) and talks ADS to it.
#   Its servo lag and stiffness come from the plant and scenario its sim_config composes
#   (default config/sim.yaml); any entry with `sim: true` is another simulated cell.

targets:
  sim:
    sim: true
    sim_config: sim.yaml          # relative to this file
    preset: guarded-paper-cell    # sim.yaml composes the paper cell (servo lag 60 ms)

  # A real cell, for example (uncomment and fill in, then `cellctl --target cx5130 status`):
  # cx5130:
  #   net_id: 5.80.201.232.1.1
  #   host: 192.168.10.20
  #   port: 48898
  #   local_net_id: 192.168.10.2.1.1
  #   servo_lag_s: 0.020
  #   stiffness_range_n_per_m: [1000, 100000]
  #   delay_cycles: 1
  #   preset: guarded-fast-cell

# default_target: cx5130
