"""spinid: system identification and airframe design for passively self-rotating multirotors.

Conventions used everywhere in the package (paper, Sec. IV-A):

* world frame W: z up (ENU-like); body frame B: front-left-up (FLU);
* quaternions are Hamilton, scalar first ``[w, x, y, z]``, rotating body vectors into
  the world frame (``v_W = R(q) v_B``);
* SI units, spelled in column and key names (``_m``, ``_mps``, ``_radps``, ``_n`` ...).
"""

__version__ = "0.1.0"
