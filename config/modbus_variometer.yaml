# Register map of the simulated Modbus variometer / data logger (see diflux.drivers.protocols).
# value = raw * scale + offset; types int16, uint16, int32, uint32, float32.
name: modbus_variometer
table: input            # input (FC4) or holding (FC3) registers
word_order: big         # order of the 16-bit words of 32-bit values
byte_order: big         # order of the bytes inside each word
device_id: 1
fields:
  x: {address: 0, type: float32, unit: nT}
  y: {address: 2, type: float32, unit: nT}
  z: {address: 4, type: float32, unit: nT}
  time_s: {address: 6, type: uint32, unit: s}
  time_ms: {address: 8, type: uint16, unit: ms}
  counter: {address: 9, type: uint16, unit: "1"}
time: {seconds: time_s, milliseconds: time_ms}
counter: counter
