"""The paper's reference paths ``p_ref = f(lambda)`` and their tangents (numpy only).

Workspace coordinates as in puma_sim: ``[x y z alpha beta gamma]``, m and rad.
"""

import math

import numpy as np

#: Orientation profiles: constant (§4.2) or through the wrist singularity (eq. 26).
ORIENTATIONS = ('constant', 'wrist_singularity')


class HelixPath:
    """Helix of eq. (25) starting at ``start``, with an orientation profile.

    :param start: ``p_ref(0)``, shape (6,), m and rad
    :param orientation: ``'constant'`` keeps ``start``'s angles (§4.2); ``'wrist_singularity'``
        adds eq. (26)'s profile to them (``beta`` +lambda/2 up to pi, then ``gamma`` +(lambda-pi)/2),
        which from ``[0, pi/2, 0]`` is eq. (26) exactly
    :param radius: helix radius, m (0.1 in the paper)
    :param pitch: descent per radian of lambda, m (0.1 in the paper)
    :param lambda_end: end of the motion parameter (2 pi in the paper)
    """

    def __init__(self, start, orientation='constant', radius=0.1, pitch=0.1, lambda_end=2.0 * math.pi):
        start = np.array(start, dtype=float)
        if start.shape != (6,) or not np.all(np.isfinite(start)):
            raise ValueError(f'path start must be 6 finite numbers [x y z alpha beta gamma], got {start}')
        if orientation not in ORIENTATIONS:
            raise ValueError(f'orientation {orientation!r} is not one of {ORIENTATIONS}')
        if not lambda_end > 0.0:
            raise ValueError(f'lambda_end must be > 0, got {lambda_end}')
        self.start = start
        self.orientation = orientation
        self.radius = float(radius)
        self.pitch = float(pitch)
        self.lambda_end = float(lambda_end)

    def f(self, lam):
        """``p_ref = f(lambda)`` (eqs. 1, 25, 26), shape (6,)."""
        r, c = self.radius, self.pitch
        out = self.start.copy()
        out[0] += r * (math.cos(lam) - 1.0)  # eq. (25)
        out[1] += r * math.sin(lam)
        out[2] -= c * lam
        if self.orientation == 'wrist_singularity':  # eq. (26)
            if lam <= math.pi:
                out[4] += lam / 2.0
            else:
                out[4] += math.pi / 2.0
                out[5] += (lam - math.pi) / 2.0
        return out

    def df_dlambda(self, lam):
        """Tangent ``df/dlambda`` (eq. 2), shape (6,); at the kink of eq. (26) the left derivative."""
        r, c = self.radius, self.pitch
        out = np.zeros(6)
        out[0] = -r * math.sin(lam)
        out[1] = r * math.cos(lam)
        out[2] = -c
        if self.orientation == 'wrist_singularity':
            if lam <= math.pi:
                out[4] = 0.5
            else:
                out[5] = 0.5
        return out
