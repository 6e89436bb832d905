#!/usr/bin/env python3
"""Writes tests/data/lfilter/cases.json: inputs x and scipy.signal.lfilter(num, den, x) outputs
for the `transfer_function` block's reference test (tests/integration/std_blocks.rs).

Run once, in a throwaway virtual env (the tests never need scipy):
    python3 -m venv /tmp/sp && /tmp/sp/bin/pip install scipy
    /tmp/sp/bin/python scripts/make-lfilter-reference.py
Floats are written with repr(), which round-trips exactly.
"""
import json
import pathlib

import numpy as np
import scipy
from scipy import signal

N = 300
rng = np.random.default_rng(12)
# A recorded input: a step at k = 20, a slow sine and seeded Gaussian noise.
k = np.arange(N)
x = (k >= 20) * 1.0 + 0.5 * np.sin(0.05 * k) + 0.3 * rng.standard_normal(N)

b_butter, a_butter = signal.butter(4, 0.2)
cases = [
    # den[0] != 1: lfilter divides both by it.
    ("den0_not_one", [0.5, 0.2], [2.0, -1.2, 0.4]),
    # num[0] = 0 (no feedthrough), numerator longer than the denominator.
    ("strictly_proper", [0.0, 1.0, 0.5, 0.25], [1.0, -0.3]),
    # A fourth-order Butterworth low-pass (cut-off 0.2 of Nyquist).
    ("butter4", list(b_butter), list(a_butter)),
    # FIR only.
    ("fir", [0.25, 0.5, 0.25], [1.0]),
]
out = {
    "generator": f"scipy {scipy.__version__}, numpy {np.__version__}: scipy.signal.lfilter(num, den, x)",
    "x": [float(v) for v in x],
    "cases": [
        {
            "name": name,
            "num": [float(v) for v in num],
            "den": [float(v) for v in den],
            "y": [float(v) for v in signal.lfilter(num, den, x)],
        }
        for name, num, den in cases
    ],
}
path = pathlib.Path(__file__).resolve().parent.parent / "tests/data/lfilter/cases.json"
path.write_text(json.dumps(out, indent=1) + "\n")
print(f"wrote {path}")
