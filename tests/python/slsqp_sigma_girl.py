"""Reference Σ-GIRL minimisation with scipy's SLSQP, as the authors' code does it
(10 random restarts on the simplex, ftol 1e-8), for comparison with regimewatch's global
search. Usage: slsqp_sigma_girl.py JACOBIANS.npy SEED  ->  prints a JSON object.

The objective is the same formula as regimewatch's (textbook Ledoit–Wolf on the centred
per-episode vectors, Σ = Σ̂/n):  f(ω) = (Jω)ᵀ [(ω⊗I)ᵀ Σ (ω⊗I)]⁻¹ (Jω).
"""
import json
import sys

import numpy as np
from scipy.optimize import minimize


def ledoit_wolf(x):
    n, p = x.shape
    xc = x - x.mean(axis=0)
    s = xc.T @ xc / (n - 1)
    m = np.trace(s) / p
    d2 = np.sum((s - m * np.eye(p)) ** 2) / p
    b2 = sum(np.sum((np.outer(r, r) - s) ** 2) for r in xc) / (n * n) / p
    b2 = min(b2, d2)
    sh = b2 / d2 if d2 > 0 else 1.0
    return sh * m * np.eye(p) + (1 - sh) * s


def main():
    jac = np.load(sys.argv[1])  # (n, d, q)
    seed = int(sys.argv[2])
    n, d, q = jac.shape
    # vec() column stacking: index v*d + u.
    x = jac.transpose(0, 2, 1).reshape(n, d * q)
    sigma = ledoit_wolf(x) / n
    mu = jac.mean(axis=0)  # d x q

    def f(w):
        k = np.kron(w.reshape(-1, 1), np.eye(d))
        a = k.T @ sigma @ k
        g = mu @ w
        return float(g @ np.linalg.solve(a, g))

    rng = np.random.default_rng(seed)
    best = None
    for _ in range(10):
        w0 = rng.uniform(size=q)
        w0 /= w0.sum()
        r = minimize(f, w0, method="SLSQP", bounds=[(0, 1)] * q,
                     constraints={"type": "eq", "fun": lambda w: np.sum(w) - 1},
                     options={"ftol": 1e-8})
        w = np.clip(r.x, 0, None)
        w /= w.sum()
        v = f(w)
        if best is None or v < best[0]:
            best = (v, w)
    print(json.dumps({"objective": best[0], "weights": best[1].tolist()}))


if __name__ == "__main__":
    main()
