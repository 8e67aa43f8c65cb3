"""Instrument drivers: transports, pure protocol codecs, devices and the acquisition hub."""
