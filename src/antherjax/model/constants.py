"""Constants of the model shared across layers: case names, the lily's Table 1 values in SI
units, and the normal hydration range of a dehydrating anther."""

from __future__ import annotations

#: Case codes carried by result objects, and their names (MODEL.md §3).
CASE_NAMES = {1: "I", 2: "II", 3: "III"}
CASE_CODES = {name: code for code, name in CASE_NAMES.items()}

# Lily, paper Table 1 (SI units).
#: Locule wall length L0* (m).
LILY_L0 = 2.0e-3
#: Locule half-width x0* (m).
LILY_X0 = 0.67e-3
#: Half the endothecium thickness h* (m).
LILY_H = 0.05e-3
#: Endothecial bending stiffness D* (Pa m³).
LILY_D = 2.0e-6
#: Extensional stiffnesses (N/m per unit anther length) implied by Fig. 2's α = 1000, β = 0.2
#: with L0* and D*: k⁻* = αD*/L0*², k⁺* = βk⁻*. The paper leaves them unknown (Table 1).
LILY_K_MINUS = 1000.0 * LILY_D / LILY_L0**2  # 500 N/m
LILY_K_PLUS = 0.2 * LILY_K_MINUS  # 100 N/m

#: A speculated normal range of hydration (dry, wet) (Fig. 3 draws one without numbers).
#: Chosen so that it contains the wild type's opening (λ0⁺ = 1.40) and not the Fig. 3
#: mutant's (1.23).
NORMAL_RANGE = (1.3, 1.9)
