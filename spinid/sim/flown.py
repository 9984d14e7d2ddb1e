"""The identified model a simulation's truth plant flies: a ``spinid fit logs`` params file.

``--params P.toml`` on ``spinid simulate``, ``sweep-alpha`` and ``calibrate-uncertainty``
loads the file once (:func:`load_flown_model`) and every run applies it to its airframe
(:meth:`FlownModel.apply`), so the design loop flies what the user's own flights identified
instead of prototype II's coefficients:

* a file with an ``[aero_model]`` (``fit logs --regressors rotor-aero|FILE.toml``): its
  paper terms ``D/m`` (eq. 5) and ``c, A_v, B_omega`` (eq. 8) replace the airframe's, and its
  rotor-level terms (:mod:`spinid.model.rotor_aero`: rotor drag, axial inflow, translational
  lift, their moments, hub moment, per-rotor ``dk_t_i``) are added to the truth plant
  (:func:`spinid.sim.plant.truth_parameters`);
* otherwise its ``[aero]`` groups replace the airframe's, group by group (an unidentified,
  absent group keeps the airframe's), as ``load_airframe(airframe, params)`` merges them.

Carry-over across alpha (the sweep flies one params file at every alpha; the paper likewise
keeps prototype II's identified coefficients for every prototype, Sec. VI-B):

* **alpha-independent**: ``D/m``, ``c_x, c_y``, the roll and pitch rows of ``A_v`` and
  ``B_omega`` are lumped body-frame coefficients and are flown unchanged at every alpha; so
  are the airframe file's mass, inertia, ``k_t``, ``kappa_tau`` and ``tau_m``. The
  controller's nominal model knows ``D/m`` and nothing else of them
  (:func:`spinid.sim.models.nominal_airframe`).
* **not flown**: the yaw row (``c_z``, ``A_v[z, :]``, ``B_omega[z, :]``) - the truth's yaw
  moment is the yaw-damping law (the sweep's, or the uncertainty profile's), because the
  spin it sets is what the sweep predicts at each alpha; and an identified ``[allocation]``
  (``k_t``, ``M`` of a commands-only fit) - the plant's allocation is ``M(alpha)`` of eq. (1).
* **scale with the rotor positions M(alpha) moves**: the rotor-level terms are per-rotor
  coefficients, evaluated at each alpha's hub positions ``r_i(alpha)`` (eq. 1: the rear hubs
  at ``x = -alpha L``) and at the rotor speeds of its hover thrust split (eq. 2); their
  moments grow with the lever arms, their forces with the rotor speeds.

Provenance: :meth:`FlownModel.provenance` (the file as given and its SHA-256) goes into the
sweep report, ``--json`` and the calibrated profile.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from spinid.digest import file_sha256
from spinid.model.airframe import AeroCoefficients, Airframe, read_params_aero

#: the statement of what the truth flies at every alpha (reports, ``--json``, profiles)
CARRY_OVER = ("paper terms D/m, c_xy, A_v and B_omega roll/pitch rows flown unchanged at "
              "every alpha (alpha-independent, as the paper keeps prototype II's); yaw row "
              "replaced by the yaw-damping law; rotor-level terms evaluated at each alpha's "
              "rotor positions r_i(alpha) and thrust split (they scale with the arms M(alpha) "
              "moves); mass, inertia, k_t, tau_m from the airframe")


@dataclass(frozen=True)
class FlownModel:
    """The aerodynamics of one params file, as the truth plant flies them.

    Attributes
    ----------
    path : str
        The params file as given.
    sha256 : str
        Its SHA-256 (hex).
    aero : AeroCoefficients
        The paper terms that replace the airframe's (``None`` fields: keep the airframe's).
    rotor_terms : tuple of (str, float)
        Rotor-level coefficients of an ``[aero_model]`` (:func:`spinid.sim.plant.
        rotor_aero_vector` names); empty for a paper-terms file.
    source : str
        ``aero`` or ``aero_model (<library>)``: which table the model came from.
    coefficients : dict of str to float
        Every selected term of an ``[aero_model]`` by name (paper and rotor-level); empty
        for a paper-terms file.
    """

    path: str
    sha256: str
    aero: AeroCoefficients
    rotor_terms: tuple[tuple[str, float], ...] = ()
    source: str = "aero"
    coefficients: dict[str, float] = dataclasses.field(default_factory=dict, compare=False)

    def apply(self, airframe: Airframe) -> Airframe:
        """``airframe`` with this model's paper terms (module docstring)."""
        given = {f.name: getattr(self.aero, f.name) for f in dataclasses.fields(self.aero)
                 if getattr(self.aero, f.name) is not None}
        return airframe.with_aero(dataclasses.replace(airframe.aero, **given))

    def describe(self) -> str:
        """One line: the file, its hash and what it holds."""
        rotor = f", {len(self.rotor_terms)} rotor-level term(s)" if self.rotor_terms else ""
        return f"{self.path} (sha256 {self.sha256[:12]}, {self.source}{rotor})"

    def provenance(self) -> dict:
        """File, SHA-256, source table, rotor-level terms and the carry-over statement."""
        return {"file": self.path, "sha256": self.sha256, "source": self.source,
                "rotor_terms": dict(self.rotor_terms), "carry_over": CARRY_OVER}


def load_flown_model(path: str | Path) -> FlownModel:
    """Read a params file written by ``spinid fit logs`` (module docstring).

    Raises
    ------
    AirframeError, IdentificationError
        The file is missing, not TOML, has no ``[aero]`` table or malformed values (one line
        naming the file and key).
    """
    from spinid.identify.features import split_paper_terms
    from spinid.identify.params import read_aero_model

    path = str(path)
    model = read_aero_model(path)
    if model is not None:
        aero, others = split_paper_terms(model.coefficients)
        return FlownModel(path, file_sha256(path), aero, tuple(sorted(others.items())),
                          f"aero_model ({model.library.name})", dict(model.coefficients))
    return FlownModel(path, file_sha256(path), read_params_aero(path))
