# Default station profile bundled with diflux (a fictitious observatory near Niemegk).
# code: IAGA-style code; latitude/longitude in degrees (east positive); elevation in metres.
# pillars: f_difference (nT) is added to the scalar magnetometer's F to get F on that pillar.
# marks: geographic azimuth (degrees from north, clockwise) of each azimuth mark seen from a pillar.
code: DFX
name: Diflux Demo Observatory
latitude: 52.07
longitude: 12.68
elevation: 78
scalar_pillar: S
pillars:
  A: {f_difference: 0.0}
  B: {f_difference: -1.6}
  S: {f_difference: 0.0}
marks:
  M1: {pillar: A, azimuth: 178.3455}
  M2: {pillar: B, azimuth: 92.1170}
