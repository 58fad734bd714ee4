#!/usr/bin/env python3
"""Magnetometer calibration on real, uncalibrated recordings, beside reference fits.

Reads `../shared/data/realmag/*.csv.gz` (next to the repository; never copied into it: see its
README for sources and units). There is no ground truth, so a fit is scored by how constant |B|
is after it on samples it did not see: 5-fold cross-validation over time-contiguous blocks
(fit on four blocks, apply to the fifth). The score of one recording is the RMS over the folds
of `100 · std(|B|) / mean(|B|)` of the held-out block, in percent.

References, written here from their papers (numpy only):
- `sphere`: linear least-squares sphere (hard iron only), `|m|² = 2 m·c + k`;
- `li_griffiths`: the ellipsoid-specific algebraic fit of Li & Griffiths (2004), k = 4;
- `quadric10`: the 10-parameter general quadric of AN4246 (unit-norm coefficients, the
  eigenvector of the smallest eigenvalue of DᵀD);
- `robust`: a robust geometric fit (Gauss–Newton on |W (m − v)| − 1 with Huber weights,
  iteratively reweighted) started from the best algebraic fit.

A planar recording (one turn axis) is scored in its turn plane (the plane of the two larger
principal directions of the raw readings): the spread of the in-plane radius after the fit
("horizontal-field spread"), beside a circle (Kasa) and an ellipse (conic) fit in that plane,
and the heading of the turn (the in-plane angle) must be monotonic.

    pip install . && python3 scripts/realmag_eval.py          # the table
    python3 scripts/realmag_eval.py --data DIR                  # another data directory
"""
import argparse
import gzip
import os
import sys

import numpy as np

FOLDS = 5
DEFAULT_DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "realmag")

# The recordings, with the keywords a user needs (the QMC5883L's datasheet scale gives ≈10 µT,
# which the default field range refuses with "check the units"; the range is widened for it).
RECORDINGS = {
    "fluxgate_magnav_flt1002_cap": {},
    "hmc5883l_razor_ahrs": {},
    "hmc5883l_sunsided_fullsphere": {},
    "hmc5883l_sunsided_rolltilt_partial": {},
    "lsm303dlhc_ubot_planar_turns": {},
    "qmc5883l_tomisuarez_handheld_filtered": {"min_field_strength": 5.0},
    "unknown06ut_alexminhao_m1": {},
}
PLANAR = {"lsm303dlhc_ubot_planar_turns"}

# Field strength known independently of the magnetometer, µT: for the aircraft, the flight
# line's mean of IGRF + anomaly map + diurnal correction as its source computed it
# (sunqinxuan/Magnetometer-Calibration, `ellipsoid_fitting/Flt1002_1002.02_info.txt`:
# mag_earth_intensity = 54085.19 nT). On a cap the held-out spread of |B| hardly sees the
# offset along the cap's axis, which trades against the fitted field strength: this shows
# which fit is nearer the real field (the fluxgate's scale taken as right).
KNOWN_FIELD = {"fluxgate_magnav_flt1002_cap": 54.085}


def load(data, name):
    with gzip.open(os.path.join(data, name + ".csv.gz"), "rt") as f:
        return np.loadtxt(f, delimiter=",", skiprows=1)


# ----------------------------------------------------------------------------- references

class Linear:
    """A calibration `W (m − v)`."""

    def __init__(self, hard_iron, soft_iron):
        self.hard_iron = np.asarray(hard_iron, float)
        self.soft_iron = np.asarray(soft_iron, float)

    def apply(self, m):
        return (m - self.hard_iron) @ self.soft_iron.T


def _from_quadric(a, linear, d):
    """`xᵀA x + 2 linearᵀx + d = 0` → `Linear`, or None if not an ellipsoid."""
    a = 0.5 * (a + a.T)
    try:
        centre = -np.linalg.solve(a, linear)
    except np.linalg.LinAlgError:
        return None
    k = centre @ a @ centre - d
    ev, q = np.linalg.eigh(a / k) if k != 0 else (np.array([-1.0]), None)
    if not np.all(ev > 0):
        ev, q = np.linalg.eigh(-a / k)
        if not np.all(ev > 0):
            return None
    w = q @ np.diag(np.sqrt(ev)) @ q.T
    return Linear(centre, w / np.cbrt(np.prod(np.sqrt(ev))))


def _scaled(m):
    centroid = m.mean(0)
    scale = np.sqrt(((m - centroid) ** 2).sum(1).mean())
    return (m - centroid) / scale, centroid, scale


def _unscale(cal, centroid, scale):
    return None if cal is None else Linear(centroid + cal.hard_iron * scale, cal.soft_iron)


def fit_sphere(m):
    x, c0, s = _scaled(m)
    a = np.c_[2 * x, np.ones(len(x))]
    sol = np.linalg.lstsq(a, (x * x).sum(1), rcond=None)[0]
    return _unscale(Linear(sol[:3], np.eye(3)), c0, s)


def _design(x):
    return np.c_[x[:, 0] ** 2, x[:, 1] ** 2, x[:, 2] ** 2, 2 * x[:, 1] * x[:, 2], 2 * x[:, 0] * x[:, 2],
                 2 * x[:, 0] * x[:, 1], 2 * x[:, 0], 2 * x[:, 1], 2 * x[:, 2], np.ones(len(x))]


def _quadric(coef):
    a, b, c, f, g, h, p, q, r, d = coef
    return np.array([[a, h, g], [h, b, f], [g, f, c]]), np.array([p, q, r]), d


def fit_quadric10(m):
    x, c0, s = _scaled(m)
    dd = _design(x)
    ev, vec = np.linalg.eigh(dd.T @ dd)
    return _unscale(_from_quadric(*_quadric(vec[:, 0])), c0, s)


def fit_li_griffiths(m):
    x, c0, s = _scaled(m)
    # Li & Griffiths order: [x², y², z², 2yz, 2xz, 2xy | 2x, 2y, 2z, 1], constraint 4J − I² = 1.
    dd = _design(x)
    s_all = dd.T @ dd
    s11, s12, s22 = s_all[:6, :6], s_all[:6, 6:], s_all[6:, 6:]
    k = 4.0
    c1 = np.zeros((6, 6))
    c1[:3, :3] = (k / 2 - 1)
    np.fill_diagonal(c1[:3, :3], -1.0)
    c1[3:, 3:] = -k / 4 * np.eye(3)
    try:
        t = -np.linalg.solve(s22, s12.T)
        ev, vec = np.linalg.eig(np.linalg.solve(c1, s11 + s12 @ t))
    except np.linalg.LinAlgError:
        return None
    ev, vec = ev.real, vec.real
    i = int(np.argmax(ev))
    v1 = vec[:, i]
    coef = np.r_[v1, t @ v1]
    return _unscale(_from_quadric(*_quadric(coef)), c0, s)


def _huber(r, scale, tuning=1.345):
    """Huber loss and IRLS weights of residuals `r` at robust scale `scale`."""
    a = np.abs(r) / (tuning * scale)
    loss = np.where(a <= 1, 0.5 * a * a, a - 0.5)
    return loss.sum(), np.where(a <= 1, 1.0, 1.0 / np.maximum(a, 1e-12))


def fit_robust(m, start=None, iterations=40):
    """Robust geometric fit started from `start` (default: the best algebraic fit):
    Levenberg–Marquardt on the Huber loss of `|W (m − v)| − 1` (W symmetric, 9 parameters),
    the robust scale re-estimated (1.4826 · median |r|) at every iteration."""
    x, c0, s = _scaled(m)
    if start is None:
        start = best_of([fit_li_griffiths, fit_quadric10, fit_sphere], m)
        if start is None:
            return None
    v = (start.hard_iron - c0) / s
    w = start.soft_iron
    w = w / np.mean(np.linalg.norm((x - v) @ w.T, axis=1))
    iu = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]

    def unpack(p):
        ww = np.zeros((3, 3))
        for k, (i, j) in enumerate(iu):
            ww[i, j] = ww[j, i] = p[3 + k]
        return p[:3], ww

    def resid(p):
        vv, ww = unpack(p)
        return np.linalg.norm((x - vv) @ ww.T, axis=1) - 1.0

    p = np.r_[v, [w[i, j] for i, j in iu]]
    damping = 1e-3
    for _ in range(iterations):
        r = resid(p)
        scale = 1.4826 * np.median(np.abs(r)) + 1e-12
        loss, weights = _huber(r, scale)
        jac = np.empty((len(x), 9))
        for k in range(9):
            dp = np.zeros(9)
            dp[k] = 1e-7
            jac[:, k] = (resid(p + dp) - r) / 1e-7
        a = jac.T @ (jac * weights[:, None])
        g = jac.T @ (weights * r)
        for _ in range(10):
            step = np.linalg.solve(a + damping * np.diag(np.diag(a)), -g)
            if _huber(resid(p + step), scale)[0] < loss:
                p, damping = p + step, max(damping / 3, 1e-9)
                break
            damping *= 10
        else:
            break
        if np.linalg.norm(step) < 1e-10:
            break
    vv, ww = unpack(p)
    ev = np.linalg.eigvalsh(ww)
    if not np.all(ev > 0):
        return None
    return Linear(c0 + vv * s, ww / np.cbrt(np.prod(ev)))


REFERENCES = {
    "sphere": fit_sphere,
    "li_griffiths": fit_li_griffiths,
    "quadric10": fit_quadric10,
    "robust": fit_robust,
}


def spread(values):
    return 100.0 * np.std(values) / np.mean(values)


def best_of(fits, m):
    """The fit (of `fits`) with the smallest in-sample spread, or None."""
    best, best_spread = None, np.inf
    for fit in fits:
        cal = fit(m)
        if cal is None:
            continue
        sp = spread(np.linalg.norm(cal.apply(m), axis=1))
        if np.isfinite(sp) and sp < best_spread:
            best, best_spread = cal, sp
    return best


# ------------------------------------------------------------------------ planar references

def turn_plane(m):
    """Orthonormal (e1, e2, axis) of the raw readings' principal directions (axis: the smallest)."""
    ev, vec = np.linalg.eigh(np.cov((m - m.mean(0)).T))
    return vec[:, 2], vec[:, 1], vec[:, 0]


class InPlane:
    """A 2-D calibration in a fixed plane: `A (p − c)` for in-plane coordinates p."""

    def __init__(self, basis, centre, matrix):
        self.basis, self.centre, self.matrix = basis, centre, matrix

    def apply(self, m):
        p = m @ np.c_[self.basis[0], self.basis[1]]
        q = (p - self.centre) @ self.matrix.T
        return np.c_[q, np.zeros(len(q))]


def fit_circle(m, basis):
    p = m @ np.c_[basis[0], basis[1]]
    a = np.c_[2 * p, np.ones(len(p))]
    sol = np.linalg.lstsq(a, (p * p).sum(1), rcond=None)[0]
    return InPlane(basis, sol[:2], np.eye(2))


def fit_ellipse(m, basis):
    p = m @ np.c_[basis[0], basis[1]]
    c = p.mean(0)
    s = np.sqrt(((p - c) ** 2).sum(1).mean())
    x = (p - c) / s
    # a x² + b y² + 2h xy + 2p x + 2q y = 1
    dd = np.c_[x[:, 0] ** 2, x[:, 1] ** 2, 2 * x[:, 0] * x[:, 1], 2 * x[:, 0], 2 * x[:, 1]]
    a, b, h, pp, qq = np.linalg.lstsq(dd, np.ones(len(x)), rcond=None)[0]
    am = np.array([[a, h], [h, b]])
    ev, q = np.linalg.eigh(am)
    if not np.all(ev > 0):
        return None
    centre = -np.linalg.solve(am, [pp, qq])
    k = 1 + centre @ am @ centre
    w = q @ np.diag(np.sqrt(ev / k)) @ q.T
    w = w / np.sqrt(np.linalg.det(w))
    return InPlane(basis, c + centre * s, w)


def in_plane_radius(cal, m, axis):
    """|the corrected reading's component perpendicular to `axis`| (the corrected frame's axis)."""
    b = cal.apply(m)
    return np.linalg.norm(b - np.outer(b @ axis, axis), axis=1)


def corrected_axis(cal, m):
    """The turn axis in the corrected frame: the calibration's own (`turn_axis`, the project's
    planar model, which leaves the axial component uncorrected) or the smallest principal
    direction of the corrected readings."""
    axis = getattr(cal, "turn_axis", None)
    if axis is not None:
        return np.asarray(axis)
    b = cal.apply(m)
    return turn_plane(b)[2]


def heading_is_monotonic(cal, m, window=10, tolerance_deg=2.0):
    """Whether the heading of the turn (the unwrapped in-plane angle of the corrected readings)
    is monotonic: its means over consecutive `window` samples (1 s at the recording's 10 Hz,
    which averages the ~2° per-sample noise of the rests down to ~0.7°) never fall more than
    `tolerance_deg` behind their running extreme in the direction of the turn. Returns
    (monotonic, degrees turned)."""
    b = cal.apply(m)
    axis = corrected_axis(cal, m)
    e1, e2, _ = turn_plane(b - np.outer(b @ axis, axis))
    h = np.degrees(np.unwrap(np.arctan2(b @ e2, b @ e1)))
    if h[-1] < h[0]:
        h = -h
    means = h[: len(h) // window * window].reshape(-1, window).mean(1)
    return bool(np.all(np.maximum.accumulate(means) - means <= tolerance_deg)), float(h[-1] - h[0])


# --------------------------------------------------------------------------- evaluation

def folds(n):
    edges = np.linspace(0, n, FOLDS + 1).astype(int)
    for k in range(FOLDS):
        test = np.arange(edges[k], edges[k + 1])
        train = np.r_[np.arange(0, edges[k]), np.arange(edges[k + 1], n)]
        yield train, test


def project_fit(ecompass, keywords):
    def fit(m):
        return ecompass.calibrate(m, **keywords)
    return fit


def cross_validated(fit, m, score):
    """RMS over the folds of `score(cal, held_out)`; (None, message) if a fold's fit fails."""
    scores = []
    for train, test in folds(len(m)):
        try:
            cal = fit(m[train])
        except ValueError as e:
            return None, str(e)
        if cal is None:
            return None, "no ellipsoid"
        scores.append(score(cal, m[test], m[train]))
    return float(np.sqrt(np.mean(np.square(scores)))), None


def field_spread(cal, held_out, _train):
    return spread(np.linalg.norm(cal.apply(held_out), axis=1))


def planar_spread(cal, held_out, train):
    return spread(in_plane_radius(cal, held_out, corrected_axis(cal, train)))


def evaluate(data=DEFAULT_DATA, keywords=None):
    """One row per recording: the project's cross-validated spread (or its refusal) beside the
    references'. `keywords` (name → dict) override the per-recording `calibrate` keywords."""
    import ecompass

    rows = []
    for name, default_keywords in RECORDINGS.items():
        kw = dict(default_keywords, **((keywords or {}).get(name, {})))
        m = load(data, name)
        row = {"recording": name, "samples": len(m), "keywords": kw}
        project, refusal = cross_validated(project_fit(ecompass, kw), m, field_spread)
        row["project"], row["refusal"] = project, refusal
        row["references"] = {ref: cross_validated(fit, m, field_spread)[0] for ref, fit in REFERENCES.items()}
        try:
            cal = ecompass.calibrate(m, **kw)
            row["model"], row["fit_error"] = cal.model, cal.fit_error
        except ValueError as e:
            row["model"], row["fit_error"], row["message"] = None, None, str(e)
        if name in PLANAR:
            row["planar"] = project_planar(ecompass, kw, m, row)
        if name in KNOWN_FIELD:
            row["field"] = fitted_fields(ecompass, kw, m)
        rows.append(row)
    return rows


def fitted_fields(ecompass, kw, m):
    """Field strength (µT, mean |B| after a fit on the whole log) of the project and of each
    reference."""
    out = {"project": float(ecompass.calibrate(m, **kw).field_strength)}
    for ref, fit in REFERENCES.items():
        cal = fit(m)
        out[ref] = None if cal is None else float(np.mean(np.linalg.norm(cal.apply(m), axis=1)))
    return out


def project_planar(ecompass, kw, m, row):
    basis = turn_plane(m)
    circle = {"circle": lambda mm: fit_circle(mm, turn_plane(mm)), "ellipse": lambda mm: fit_ellipse(mm, turn_plane(mm))}
    out = {"references": {k: cross_validated(f, m, planar_spread)[0] for k, f in circle.items()}}
    out["project"], out["refusal"] = cross_validated(project_fit(ecompass, kw), m, planar_spread)
    try:
        cal = ecompass.calibrate(m, **kw)
        out["monotonic"], out["turned_deg"] = heading_is_monotonic(cal, m)
    except ValueError as e:
        out["monotonic"], out["turned_deg"], out["message"] = False, 0.0, str(e)
    out["reference_monotonic"] = heading_is_monotonic(fit_circle(m, basis), m)[0]
    return out


def best_reference(row):
    values = [v for v in row["references"].values() if v is not None]
    return min(values) if values else None


def print_table(rows, out=sys.stdout):
    refs = list(REFERENCES)
    print("| recording | project % | model | " + " | ".join(f"{r} %" for r in refs) + " | ratio to best |", file=out)
    print("|---|---|---|" + "---|" * len(refs) + "---|", file=out)
    for r in rows:
        best = best_reference(r)
        proj = "refused" if r["project"] is None else f"{r['project']:.3f}"
        ratio = "—" if r["project"] is None or best is None else f"{r['project'] / best:.3f}"
        if "planar" in r:
            # A planar calibration leaves the axial component uncorrected: scored in its plane.
            ratio = "planar, below"
        cells = " | ".join("—" if r["references"][k] is None else f"{r['references'][k]:.3f}" for k in refs)
        print(f"| {r['recording']} | {proj} | {r['model'] or '—'} | {cells} | {ratio} |", file=out)
    for r in rows:
        if "field" in r:
            fields = ", ".join(f"{k} {v:.2f}" for k, v in r["field"].items() if v is not None)
            print(f"- {r['recording']}: fitted field strength, µT (whole log): {fields}; known: "
                  f"{KNOWN_FIELD[r['recording']]:.2f}", file=out)
        if r["refusal"]:
            print(f"- {r['recording']}: refused: {r['refusal']}", file=out)
        if "planar" in r:
            p = r["planar"]
            best = min(v for v in p["references"].values() if v is not None)
            proj = "refused" if p["project"] is None else f"{p['project']:.3f} %"
            ratio = "—" if p["project"] is None else f"{p['project'] / best:.3f}"
            print(f"- {r['recording']} (planar): horizontal-field spread {proj}, circle "
                  f"{p['references']['circle']:.3f} %, ellipse {p['references']['ellipse']:.3f} % "
                  f"(ratio to best {ratio}); heading "
                  f"monotonic: {p['monotonic']} over {p['turned_deg']:.0f}° (circle fit: "
                  f"{p['reference_monotonic']})", file=out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=DEFAULT_DATA)
    args = parser.parse_args()
    if not os.path.isdir(args.data):
        sys.exit(f"no data at {os.path.abspath(args.data)}")
    print_table(evaluate(args.data))


if __name__ == "__main__":
    main()
