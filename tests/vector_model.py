"""The instrument model in its vector form, written apart from ``diflux.core.model`` as a test oracle.

S = c F b . (P(phi, xi + eps) + delta u) + s_off, with the field's unit vector b (x north, y east,
z down), the telescope's pointing vector P and the horizontal unit vector u perpendicular to the
telescope (docs/physics.md, "The model").  Angles in rad, F and S in nT.
"""

from __future__ import annotations

import numpy as np


def fluxgate_reading_vector(D, I, F, phi, xi, delta=0.0, eps=0.0, s_off=0.0, c=1.0):  # noqa: E741
    """S (nT) for the field (D, I rad, F nT) and the telescope (phi, xi rad); arrays broadcast."""
    D, I, phi = (np.asarray(x, dtype=float) for x in (D, I, phi))  # noqa: E741
    xe = np.asarray(xi, dtype=float) + eps
    b = np.stack([np.cos(I) * np.cos(D), np.cos(I) * np.sin(D), np.sin(I)], axis=-1)
    P = np.stack([np.cos(phi) * np.sin(xe), np.sin(phi) * np.sin(xe), -np.cos(xe)], axis=-1)
    u = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1)
    return c * np.asarray(F, dtype=float) * np.sum(b * (P + delta * u), axis=-1) + s_off
