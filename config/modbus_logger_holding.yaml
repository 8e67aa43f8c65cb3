# Example register map of a data logger with HEZ channels in holding registers, 32-bit
# integers in pT (scale 0.001 nT), low word first ("little" word order), no time registers.
name: modbus_logger_holding
table: holding
word_order: little
byte_order: big
device_id: 1
fields:
  h: {address: 200, type: int32, scale: 0.001, unit: nT}
  e: {address: 202, type: int32, scale: 0.001, unit: nT}
  z: {address: 204, type: int32, scale: 0.001, unit: nT}
  sequence: {address: 206, type: uint16, unit: "1"}
counter: sequence
