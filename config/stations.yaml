# Observatory codes known to diflux without a station profile: geodetic latitude and longitude in
# degrees (east positive), elevation in metres.  Used for the expected field (IGRF) when a session
# names its station only by code.  Add a station profile (config/station.yaml) for pillars and marks.
NGK: {name: Niemegk, latitude: 52.072, longitude: 12.675, elevation: 78}
WIC: {name: Conrad Observatory, latitude: 47.928, longitude: 15.862, elevation: 1087}
DED: {name: Deadhorse, latitude: 70.356, longitude: -148.793, elevation: 10}
TTB: {name: Tatuoca, latitude: -1.205, longitude: -48.513, elevation: 10}
HYB: {name: Hyderabad, latitude: 17.417, longitude: 78.550, elevation: 500}
WNG: {name: Wingst, latitude: 53.743, longitude: 9.073, elevation: 50}
BOU: {name: Boulder, latitude: 40.137, longitude: -105.237, elevation: 1682}
FRD: {name: Fredericksburg, latitude: 38.205, longitude: -77.373, elevation: 69}
HER: {name: Hermanus, latitude: -34.425, longitude: 19.225, elevation: 26}
ABG: {name: Alibag, latitude: 18.638, longitude: 72.872, elevation: 7}
HON: {name: Honolulu, latitude: 21.316, longitude: -158.000, elevation: 4}
ESK: {name: Eskdalemuir, latitude: 55.314, longitude: -3.206, elevation: 245}
RES: {name: Resolute Bay, latitude: 74.690, longitude: -94.894, elevation: 30}
ASC: {name: Ascension Island, latitude: -7.949, longitude: -14.378, elevation: 177}
