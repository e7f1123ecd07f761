"""The claims the overdamped presets test (``overdamped-3d``, ``ot2d``), and the correlation-length claim.

Hatano's paper, in its discussion of the Olsson–Teitel form: "We indeed obtain β ≃ 1.7 for a three dimensional
system with overdamp dynamics, which is to be presented elsewhere" — no data are shown. Olsson and Teitel
[PRL 99, 178001 (2007)], 2D bidisperse disks (1 : 1.4), overdamped: Δ = 1.2 ± 0.1 and β = 1.7 ± 0.2 (as quoted
by Hatano, Eq. (8); the PRL's own text was not available to check them, nor ρ_c = 0.8415; later revisions of the
same group: docs/reproduce.md). The correlation length: Hatano takes ξ ∝ γ^−0.25 from earlier work and derives
ξ ∝ |Φ|^−0.5 from his exponents, measuring neither; jamrheo measures ξ in every run (``docs/conventions.md``).

Every check uses the verdict rules of ``claims`` (agrees within 2σ, undetermined when the error exceeds the
check's resolution or a number cannot be computed).
"""

from __future__ import annotations

from jamrheo.reproduce.claims import (
    MODEL_NAME,
    Check,
    Claim,
    ClaimInputs,
    beta_checks,
    cell,
    claim_correlation_length,
    claim_scaling_forms,
    compare,
    exponent_row,
    within,
)

#: Olsson & Teitel 2007, 2D overdamped disks: beta and Delta (value, error), phi_J (their rho_c; no error quoted).
OT_BETA = (1.7, 0.2)
OT_DELTA = (1.2, 0.1)
OT_PHI_J = 0.8415
#: Hatano's window for phi_J (3D), also the expectation for 3D overdamped dynamics (point J is a property of the
#: packings, not of the dynamics).
PHI_J_WINDOW_3D = (0.645, 0.648)
#: Largest error at which a check can be judged: for beta small enough that the inertial 0.7 cannot agree with
#: 1.7 +- 0.2 (|1.7 - 0.7| > 2 sqrt(0.25^2 + 0.2^2) = 0.64).
RESOLUTION = {"beta": 0.25, "delta": 0.25, "phi_j": 0.01}


def _claim_beta(inputs: ClaimInputs, dimension: int) -> Claim:
    if dimension == 3:
        claim = Claim(1, "β ≈ 1.7 for 3D overdamped dynamics (Hatano, unpublished)",
                      "“We indeed obtain β ≃ 1.7 for a three dimensional system with overdamp dynamics, which is to be "
                      "presented elsewhere.” (no data shown)",
                      "β from the Olsson–Teitel fit of S and b − a of Hatano's collapse of S (each with stat and "
                      "sys), against 1.7 ± 0.2 (Olsson–Teitel's 2D error, the only one stated); the relation "
                      "between the two is claim 5.")
    else:
        claim = Claim(1, "β = 1.7 ± 0.2 (Olsson–Teitel, 2D overdamped)",
                      "Olsson and Teitel, PRL 99, 178001 (2007): γ/S = |Φ|^β f(S/|Φ|^Δ) with β = 1.7 ± 0.2.",
                      "β from the Olsson–Teitel fit of S and b − a of Hatano's collapse of S; the relation between "
                      "the two is claim 5.")
    for model in inputs.models:
        claim.checks.extend(beta_checks(inputs, model, *OT_BETA, RESOLUTION["beta"], "1.7 ± 0.2"))
    return claim


def _claim_delta(inputs: ClaimInputs, dimension: int) -> Claim:
    claim = Claim(2, "Δ = 1.2 ± 0.1 (Olsson–Teitel, 2D overdamped)",
                  "Olsson and Teitel (2007): the stress scale S ∝ |Φ|^Δ with Δ = 1.2 ± 0.1 in 2D.",
                  "Δ of the Olsson–Teitel fit and a = y_Φ of Hatano's collapse of S (the two forms give Δ = a). "
                  "In 3D nobody published a value: reported, not judged.")
    for model in inputs.models:
        ot = (inputs.payload or {}).get("olsson_teitel", {}).get(model)
        row = exponent_row(inputs.payload, model, "shear_stress")
        name = MODEL_NAME[model]
        if dimension == 3:
            value = cell(ot, "delta")
            claim.checks.append(Check(f"{name}, Δ of the Olsson–Teitel fit", value, cell(ot, "delta_err"),
                                      cell(ot, "delta_sys"),
                                      "no published 3D value", "undetermined",
                                      "reported for the record: no published 3D overdamped Δ to compare with"))
            continue
        claim.checks.append(compare(f"{name}, Δ of the Olsson–Teitel fit", cell(ot, "delta"), cell(ot, "delta_err"),
                                    cell(ot, "delta_sys"), *OT_DELTA, RESOLUTION["delta"]))
        claim.checks.append(compare(f"{name}, a of the collapse of S", cell(row, "a"), cell(row, "a_err"),
                                    cell(row, "a_sys"), *OT_DELTA, RESOLUTION["delta"]))
    return claim


def _claim_phi_j(inputs: ClaimInputs, dimension: int) -> Claim:
    if dimension == 3:
        claim = Claim(3, "φ_J in Hatano's window 0.645–0.648", "Point J is a property of the packing, not of the "
                      "dynamics: 3D overdamped flow should jam where Hatano's inertial flow does.",
                      "φ_J fitted in the collapse of S and P_zz (stat and sys), against [0.645, 0.648].")
    else:
        claim = Claim(3, "φ_J = 0.8415 (Olsson–Teitel, 2D)", "Olsson and Teitel's ρ_c = 0.8415 for the 1 : 1.4 disks.",
                      "φ_J fitted in the collapse of S and P_zz (stat and sys), against 0.8415.")
    for model in inputs.models:
        for observable, symbol in (("shear_stress", "S"), ("pressure_zz", "P_zz")):
            row = exponent_row(inputs.payload, model, observable)
            label = f"{MODEL_NAME[model]}, φ_J from {symbol}"
            value, stat, sys = cell(row, "phi_j_fit"), cell(row, "phi_j_fit_err"), cell(row, "phi_j_fit_sys")
            if dimension == 3:
                claim.checks.append(within(label, value, stat, sys, *PHI_J_WINDOW_3D, RESOLUTION["phi_j"]))
            else:
                claim.checks.append(compare(label, value, stat, sys, OT_PHI_J, 0.0,
                                            RESOLUTION["phi_j"]))
    return claim


def evaluate_overdamped_claims(inputs: ClaimInputs, dimension: int) -> list[Claim]:
    """The overdamped presets' claims: β, Δ, φ_J, ξ and the relation between the two scaling forms."""
    return [_claim_beta(inputs, dimension), _claim_delta(inputs, dimension), _claim_phi_j(inputs, dimension),
            claim_correlation_length(inputs, 4), claim_scaling_forms(inputs, 5)]
