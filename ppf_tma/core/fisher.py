"""Fisher information of one bearing about its true value, under every noise model of
:class:`~ppf_tma.core.models.BearingNoise`: the ``R^-1`` of the Cramér-Rao bound's recursion
(:mod:`ppf_tma.core.crlb`) for the noise that made the data, as its model
(:attr:`BearingNoise.model <ppf_tma.core.models.BearingNoise.model>`, :mod:`ppf_tma.core.noise`)
gives it.

* Gaussian ``sigma``: ``J = 1 / sigma^2``.
* Student-t, scale ``sigma``, ``nu`` degrees of freedom: ``J = (nu + 1) / ((nu + 3) sigma^2)``
  (Lange, Little & Taylor 1989).
* Contaminated: with probability ``eps`` the bearing is uniform on the circle, so its density
  about the truth is ``p(w) = (1 - eps) f(w) + eps / (2 pi)`` on ``[-pi, pi)`` with ``f`` the
  Gaussian or Student-t core wrapped onto the circle.  Its location information
  ``J = int p'(w)^2 / p(w) dw`` (the uniform part has no slope) has no closed form; it is
  computed by composite Gauss-Legendre quadrature on panels that follow the core's scale
  (:func:`~ppf_tma.core.contaminated.mixture_information`, checked against ``scipy.integrate.quad``
  in the tests).
* Missed scans: a scan has a bearing with probability ``P_D``, so the expected information
  of a scan is ``P_D J`` (the information-reduction-factor bound of Niu, Willett &
  Bar-Shalom 2001).  By Jensen's inequality it lies below the mean over detection sequences
  of the conditional bound, so it stays a lower bound, if a less tight one.
"""

from __future__ import annotations

from ppf_tma.core.contaminated import mixture_information
from ppf_tma.core.models import BearingNoise

# mixture_information is the contaminated model's; it is named here too, beside the bound's
# other information functions.
__all__ = ["location_information", "mixture_information", "scan_information"]


def location_information(noise: BearingNoise) -> float:
    """Fisher information of one bearing that is present, rad^-2 (see the module doc).

    :param noise: the noise that made the bearings.
    """
    return noise.model.information(noise.sigma_rad)


def scan_information(noise: BearingNoise) -> float:
    """Expected Fisher information of one scan, ``P_D J``, rad^-2.

    :param noise: the noise that made the bearings (with its detection probability).
    """
    return noise.detection_probability * location_information(noise)
