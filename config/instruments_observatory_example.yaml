# Example of a field set-up (copy and edit; run `diflux monitor --config THIS_FILE`).
# USB serial adapters by their stable udev names, a custom fluxgate line format, a Modbus
# data logger on the observatory network.
instruments:
  fluxgate:
    driver: fluxgate
    port: /dev/serial/by-id/usb-FTDI_fluxgate-if00-port0
    baudrate: 9600
    line_format:              # e.g. "S= -123.4 nT OK": regex groups name the values
      name: mag01h-like
      pattern: 'S=\s*(?P<s>[-+]?\d+(?:\.\d+)?) nT (?P<status>[A-Z]+)'
      template: 'S={s:+09.1f} nT {status}'
      status_group: status
      ok_status: [OK]
    sign: -1                  # sensor mounted reversed
    latency: 0.015            # s: analogue filter + electronics delay
    stale_after: 1.0
  variometer:
    driver: lemi
    port: /dev/serial/by-id/usb-Prolific_lemi-if00-port0
    baudrate: 115200
    orientation: hez
    max_clock_difference: 0.1 # s: warn when GPS time and host time disagree more
  scalar:
    driver: gsm90
    port: /dev/ttyUSB2
    stale_after: 6.0          # GSM-90 cycling every 5 s
  logger:
    driver: modbus
    role: variometer
    host: 192.168.10.20
    port: 502
    register_map: modbus_logger_holding
    poll_interval: 0.05
    timeout: 0.5
