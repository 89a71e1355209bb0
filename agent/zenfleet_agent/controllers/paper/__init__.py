"""The paper's controller layers (§3.1–3.5), one small pure module each, and their composition.

- :mod:`.l0_motion` — Layer 0, low-level motion controller, eq. 2–10.
- :mod:`.l1_avoidance` — Layer 1, obstacle avoidance (OA), eq. 11–18.
- :mod:`.l2_goal` — Layer 2, drive toward goal (DTG), eq. 19–25.
- :mod:`.arbitration` — behaviour arbitration, eq. 26–27.
- :mod:`.enables` — Layer 3, enabling and disabling features, §3.5.
- :mod:`.controller` — the layers composed into one controller step.

Every function here is pure: numbers in, numbers out, no I/O. docs/controller.md maps each
equation to its function and writes down the sign convention they share.
"""
