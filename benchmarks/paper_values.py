"""The paper's reported numbers (Tables 1-4), for side-by-side columns only.

Nothing in the pipeline reads these except the report: they are references to
compare against, never targets.
"""

from __future__ import annotations

# Table 1: mean success over six arms, by depth K = 1..4.
TABLE1_WITHIN = {
    "deliberative": (0.631, 0.592, 0.569, 0.558),
    "oracle": (0.617, 0.581, 0.569, 0.558),
    "reactive": (0.628, 0.069, 0.000, 0.003),
    "delib-reactive": ("+0.003 [-0.01, +0.02]", "+0.522 [+0.33, +0.69]", "+0.569 [+0.31, +0.82]", "+0.556 [+0.28, +0.81]"),
    "delib-oracle": ("+0.014 [-0.01, +0.03]", "+0.011 [-0.02, +0.04]", "+0.000 [-0.04, +0.03]", "0.000 [-0.02, +0.02]"),
}
TABLE1_CROSS = {
    "deliberative": (0.617, 0.583, 0.583, 0.564),
    "oracle": (0.619, 0.594, 0.575, 0.558),
    "reactive": (0.619, 0.056, 0.003, 0.000),
    "delib-reactive": ("-0.003 [-0.03, +0.03]", "+0.528 [+0.33, +0.70]", "+0.581 [+0.32, +0.83]", "+0.564 [+0.28, +0.83]"),
    "delib-oracle": ("-0.003 [-0.03, +0.02]", "-0.011 [-0.03, +0.00]", "+0.008 [-0.01, +0.02]", "+0.006 [-0.01, +0.02]"),
}
# Table 2: recurrent controls (within morphology).
TABLE2 = {
    "gru_matched": (0.467, 0.003, 0.000, 0.000),
    "gru_tuned": (0.606, 0.006, 0.000, 0.000),
    "deliberative": (0.631, 0.592, 0.569, 0.558),
    "delib-tuned": ("+0.025 [-0.01, +0.06]", "+0.586 [+0.36, +0.80]", "+0.569 [+0.31, +0.82]", "+0.558 [+0.28, +0.83]"),
}
# Table 3: depth-3 success by shared expert-rollout budget.
TABLE3_BUDGETS = (3, 10, 30, 100)
TABLE3 = {
    "deliberative": (0.067, 0.444, 0.558, 0.556),
    "oracle": (0.003, 0.047, 0.281, 0.519),
    "reactive": (0.000, 0.000, 0.000, 0.003),
    "delib-oracle": ("+0.064 [+0.039, +0.094]", "+0.397 [+0.236, +0.564]", "+0.278 [+0.122, +0.428]", "+0.036 [-0.006, +0.092]"),
}
# Table 4: cross-morphology success of the three codings; last entry pooled K = 2..4.
TABLE4 = {
    "V1": (0.631, 0.608, 0.586, 0.574, 0.590),
    "V2": (0.574, 0.506, 0.480, 0.455, 0.480),
    "V3": (0.237, 0.145, 0.091, 0.069, 0.102),
    "V1-V2": ("+0.057 [+0.010, +0.103]", "+0.102 [+0.017, +0.183]", "+0.106 [+0.042, +0.169]", "+0.119 [+0.056, +0.183]", "+0.109 [+0.041, +0.175]"),
    "p": (0.0625, 0.0781, 0.0312, 0.0312, 0.0312),
}
# Gate rows quoted in the paper.
GATE = {
    "cross pooled K=2..4": "deliberative 0.590 vs reactive 0.018, gap +0.571 [+0.337, +0.807]; depth-1 control gap -0.002",
    "coding pooled K=2..4": "V1 0.590 vs V2 0.480, gap +0.109 [+0.041, +0.175], exact p = 0.031",
}
