"""Instrument drivers: transports, pure protocol codecs, devices and the acquisition hub.

Modules (flat): ``base`` (Sample, InstrumentStatus, Device, errors), ``protocols`` (pure
encode/decode of fluxgate lines, LEMI-style frames, GSM-90 lines, Modbus register maps),
``transport`` (serial port + framers), ``stream`` (serial device base), ``fluxgate``, ``lemi``,
``gsm90``, ``modbus`` (devices), ``config`` (YAML profiles, validation), ``hub``
(AcquisitionHub).  Nothing here imports :mod:`diflux.sim`.

Typical use::

    from diflux.drivers.hub import AcquisitionHub
    with AcquisitionHub(config) as hub:        # config: path, mapping, InstrumentsConfig, None
        fg = hub.instrument("fluxgate")        # name of the primary fluxgate
        s = hub.latest(fg)                     # Sample | None; s.values["s"] in nT
        v = hub.value_at(hub.instrument("variometer"), t)   # or StaleDataError
        for name, st in hub.status().items(): ...           # st.state, st.reason
"""
