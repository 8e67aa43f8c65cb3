# The bundled default set-up: the four simulated instruments of `diflux sim`.
# Serial ports are the simulators' stable links under {sim_dir} ($DIFLUX_SIM_DIR or
# /tmp/diflux-sim-<uid>); the Modbus variometer listens on 127.0.0.1:5020.
# Per instrument: driver (fluxgate | lemi | gsm90 | modbus), role (fluxgate | variometer |
# scalar; the first of a role is the primary), latency (s, subtracted from host time stamps),
# stale_after (s without a sample before the status turns stale), buffer (samples kept).
instruments:
  fluxgate:
    driver: fluxgate
    port: "{sim_dir}/fluxgate"
    line_format: plain      # plain | labelled | pT, or a mapping with pattern/template
    sign: 1                 # -1 for a reversed sensor
    latency: 0.0
    stale_after: 1.0
  variometer:
    driver: lemi
    port: "{sim_dir}/variometer"
    orientation: hez
    latency: 0.0
    stale_after: 2.5        # one frame of ten samples per second
  scalar:
    driver: gsm90
    port: "{sim_dir}/scalar"
    latency: 0.0
    stale_after: 3.0
  modbus_variometer:
    driver: modbus
    role: variometer
    host: 127.0.0.1
    port: 5020
    register_map: modbus_variometer
    poll_interval: 0.1
    stale_after: 3.0
