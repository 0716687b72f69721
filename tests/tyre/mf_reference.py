#!/usr/bin/env python3
"""Independent check of `tvsim tire` against the published Magic Formula.

This file evaluates the MF 5.2 (PAC2002) and MF 6.1/6.2 force equations itself,
from the text of H. B. Pacejka, Tire and Vehicle Dynamics, 3rd ed. (2012),
section 4.3.2, eqs. (4.E1)-(4.E67), with the inflation-pressure terms of
Besselink, Schmeitz and Pacejka (Vehicle System Dynamics 48 sup. 1, 2010), and
reads the .tir files with its own small reader. It shares no code with
core/src/tir.c or core/src/tire_mf.c.

Checks, for every tyre file named below:
  1. `tvsim tire` output equals this evaluation at every point of a grid of
     loads, longitudinal slips and slip angles (pure slip on the axes,
     combined slip off them), CSV and JSON;
  2. the properties a fit must have, on `tvsim tire` output: the slopes at zero
     slip equal K_xkappa and K_yalpha (finite differences of the CLI's numbers),
     the peak is mu F_z at F_NOMIN, combined slip reduces both forces;
  3. the CLI's errors: a bad file exits 2 naming the line and keyword, bad
     arguments exit 2;
  4. the bundled scenarios that carry an example tyre in "tir" hold the text of
     scenarios/tyres/*.tir verbatim.
Prints one line per failure, then "N passed, M failed"; exits 1 on a failure.

usage: mf_reference.py TVSIM_BINARY SOURCE_DIR [--table]
  --table prints the tyre checks as a Markdown table (quantity, expected, got).
"""
import json
import math
import os
import subprocess
import sys

TVSIM, SRC = sys.argv[1], sys.argv[2]
TABLE = "--table" in sys.argv
FILES = [
    "scenarios/tyres/passenger_205_55r16.tir",
    "scenarios/tyres/ev_235_45r19.tir",
    "tests/data/tir_good/mf52_pac2002.tir",
    "tests/data/tir_good/passenger_mm_kn_kpa.tir",
]
passed = failed = 0
rows = []


def check(ok, what):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print("FAIL:", what)


def record(quantity, expected, got, ok):
    rows.append((quantity, expected, got, "ok" if ok else "FAIL"))
    check(ok, "%s: expected %s, got %s" % (quantity, expected, got))


# --------------------------------------------------------------------------
# A small .tir reader: KEY = value lines, $ and ! comments, [UNITS] to SI.
UNIT = {
    "length": {"meter": 1, "meters": 1, "metre": 1, "m": 1, "mm": 1e-3, "millimeter": 1e-3,
               "cm": 1e-2, "centimeter": 1e-2, "inch": 0.0254, "in": 0.0254, "foot": 0.3048,
               "ft": 0.3048, "km": 1e3, "kilometer": 1e3},
    "force": {"newton": 1, "n": 1, "kn": 1e3, "kilonewton": 1e3, "lbf": 4.4482216152605},
    "time": {"second": 1, "s": 1, "sec": 1, "ms": 1e-3, "millisecond": 1e-3},
    "pressure": {"pascal": 1, "pa": 1, "kpa": 1e3, "kilopascal": 1e3, "bar": 1e5,
                 "psi": 6894.757293168, "mpa": 1e6},
}


def read_tir(path):
    values, units = {}, {"length": 1.0, "force": 1.0, "time": 1.0, "pressure": None}
    section = ""
    for raw in open(path, encoding="latin-1"):
        line, quote = "", None
        for ch in raw.rstrip("\r\n"):
            if quote:
                quote = None if ch == quote else quote
            elif ch in "'\"":
                quote = ch
            elif ch in "$!":
                break
            line += ch
        line = line.strip()
        if not line:
            continue
        if line.startswith("["):
            section = line.strip("[]").strip().upper()
            continue
        if "=" not in line:
            continue
        key, value = (s.strip() for s in line.split("=", 1))
        key = key.upper()
        if value[:1] in "'\"":
            value = value[1:-1]
            if section == "UNITS" and key.lower() in units:
                units[key.lower()] = UNIT[key.lower()][value.lower()]
            continue
        if section != "UNITS":
            values[key] = float(value)
    L, F, T = units["length"], units["force"], units["time"]
    P = units["pressure"] if units["pressure"] is not None else F / (L * L)
    for k, f in {"UNLOADED_RADIUS": L, "FNOMIN": F, "LONGVL": L / T, "NOMPRES": P,
                 "INFLPRES": P}.items():
        if k in values:
            values[k] *= f
    return values


class Tyre:
    """The coefficients with the standard's defaults for the ones a file omits."""

    DEFAULTS = {"LONGVL": 16.7, "NOMPRES": 220000.0, "PCX1": 1.0, "PCY1": 1.0, "PKY4": 2.0,
                "RCX1": 1.0, "RCY1": 1.0, "QSY7": 1.0, "LMUV": 0.0}
    SCALE = ("LFZO LCX LMUX LEX LKX LHX LVX LCY LMUY LEY LKY LKYC LHY LVY LGAY LXAL LYKA LVYKA "
             "LMY").split()

    def __init__(self, path):
        self.v = read_tir(path)
        fit = int(self.v["FITTYP"])
        self.mf52 = fit in (6, 21)
        if "INFLPRES" not in self.v:
            self.v["INFLPRES"] = self.v.get("NOMPRES", self.DEFAULTS["NOMPRES"])

    def __getattr__(self, name):
        key = name.upper()
        if key in self.v:
            return self.v[key]
        if key in self.DEFAULTS:
            return self.DEFAULTS[key]
        return 1.0 if key in self.SCALE else 0.0


def sign(x):
    return (x > 0) - (x < 0)


def forces(t, kappa, alpha, fz, combined):
    """(Fx, Fy) in ISO-W at camber 0: pure slip F_x0(kappa), F_y0(alpha) or combined."""
    gamma = 0.0
    fz0 = t.fnomin * t.lfzo                                   # (4.E1)
    dfz = (fz - fz0) / fz0                                    # (4.E2a)
    dpi = 0.0 if t.mf52 else (t.inflpres - t.nompres) / t.nompres   # (4.E2b)
    gs = gamma * t.lgay if t.mf52 else math.sin(gamma)        # gamma*, (4.E4)
    lmux, lmuy = t.lmux, t.lmuy                               # (4.E7), no slip-speed decay
    amu = 10.0                                                # (4.E8)
    lmux_p = lmux if t.mf52 else amu * lmux / (1 + (amu - 1) * lmux)
    lmuy_p = lmuy if t.mf52 else amu * lmuy / (1 + (amu - 1) * lmuy)
    eps = 1e-6
    # Longitudinal, pure slip (4.E9)-(4.E18)
    shx = (t.phx1 + t.phx2 * dfz) * t.lhx
    kx = kappa + shx
    cx = t.pcx1 * t.lcx
    mux = (t.pdx1 + t.pdx2 * dfz) * (1 + t.ppx3 * dpi + t.ppx4 * dpi ** 2) * \
        (1 - t.pdx3 * gs ** 2) * lmux
    dx = mux * fz
    ex = min(1.0, (t.pex1 + t.pex2 * dfz + t.pex3 * dfz ** 2) * (1 - t.pex4 * sign(kx)) * t.lex)
    kxk = fz * (t.pkx1 + t.pkx2 * dfz) * math.exp(t.pkx3 * dfz) * \
        (1 + t.ppx1 * dpi + t.ppx2 * dpi ** 2) * t.lkx
    bx = kxk / (cx * dx + eps)
    svx = fz * (t.pvx1 + t.pvx2 * dfz) * t.lvx * lmux_p
    fx0 = dx * math.sin(cx * math.atan(bx * kx - ex * (bx * kx - math.atan(bx * kx)))) + svx
    # Lateral, pure slip (4.E19)-(4.E30)
    a_s = math.tan(alpha)
    if t.mf52:
        kya = t.pky1 * fz0 * math.sin(2 * math.atan(fz / (t.pky2 * fz0))) * \
            (1 - t.pky3 * abs(gs)) * t.lky
        shy = (t.phy1 + t.phy2 * dfz) * t.lhy + t.phy3 * gs
        svy = fz * (t.pvy1 + t.pvy2 * dfz + (t.pvy3 + t.pvy4 * dfz) * gs) * t.lvy * lmuy_p
    else:
        kya = t.pky1 * fz0 * (1 + t.ppy1 * dpi) * (1 - t.pky3 * abs(gs)) * math.sin(
            t.pky4 * math.atan(fz / ((t.pky2 + t.pky5 * gs ** 2) * (1 + t.ppy2 * dpi) * fz0))) * \
            t.lky
        svyg = fz * (t.pvy3 + t.pvy4 * dfz) * gs * t.lkyc * lmuy_p
        kyg0 = fz * (t.pky6 + t.pky7 * dfz) * (1 + t.ppy5 * dpi) * t.lkyc
        shy = (t.phy1 + t.phy2 * dfz) * t.lhy + (kyg0 * gs - svyg) / (kya + eps)
        svy = fz * (t.pvy1 + t.pvy2 * dfz) * t.lvy * lmuy_p + svyg
    ay = a_s + shy
    cy = t.pcy1 * t.lcy
    muy = (t.pdy1 + t.pdy2 * dfz) * (1 + t.ppy3 * dpi + t.ppy4 * dpi ** 2) * \
        (1 - t.pdy3 * gs ** 2) * lmuy
    dy = muy * fz
    if t.mf52:
        ey = (t.pey1 + t.pey2 * dfz) * (1 - (t.pey3 + t.pey4 * gs) * sign(ay)) * t.ley
    else:
        ey = (t.pey1 + t.pey2 * dfz) * (1 + t.pey5 * gs ** 2 - (t.pey3 + t.pey4 * gs) * sign(ay)) \
            * t.ley
    ey = min(1.0, ey)
    by = kya / (cy * dy + eps)
    fy0 = dy * math.sin(cy * math.atan(by * ay - ey * (by * ay - math.atan(by * ay)))) + svy
    if not combined:
        return fx0, fy0, kxk, kya
    # Combined slip (4.E50)-(4.E67)
    def weight(b, c, e, x):
        return math.cos(c * math.atan(b * x - e * (b * x - math.atan(b * x))))
    bxa = (t.rbx1 + (0 if t.mf52 else t.rbx3 * gs ** 2)) * math.cos(math.atan(t.rbx2 * kappa)) \
        * t.lxal
    exa = min(1.0, t.rex1 + t.rex2 * dfz)
    gxa = weight(bxa, t.rcx1, exa, a_s + t.rhx1) / weight(bxa, t.rcx1, exa, t.rhx1)
    dvyk = muy * fz * (t.rvy1 + t.rvy2 * dfz + t.rvy3 * gs) * math.cos(math.atan(t.rvy4 * a_s))
    svyk = dvyk * math.sin(t.rvy5 * math.atan(t.rvy6 * kappa)) * t.lvyka
    shyk = t.rhy1 + t.rhy2 * dfz
    byk = (t.rby1 + (0 if t.mf52 else t.rby4 * gs ** 2)) * \
        math.cos(math.atan(t.rby2 * (a_s - t.rby3))) * t.lyka
    eyk = min(1.0, t.rey1 + t.rey2 * dfz)
    gyk = weight(byk, t.rcy1, eyk, kappa + shyk) / weight(byk, t.rcy1, eyk, shyk)
    return gxa * fx0, gyk * fy0 + svyk, kxk, kya


def tire(path, *args):
    r = subprocess.run([TVSIM, "tire", path, *args], capture_output=True, text=True)
    return r.returncode, r.stdout, r.stderr


def csv_rows(text):
    lines = text.strip().split("\n")
    assert lines[0] == "fz,kappa,alpha,fx,fy", lines[0]
    return [tuple(float(x) for x in l.split(",")) for l in lines[1:]]


def close(a, b):
    return abs(a - b) <= 1e-6 * max(1.0, abs(b))


def compare_grid(rel, t):
    fz_list = [0.4 * t.fnomin, t.fnomin, 1.3 * t.fnomin, 2.0 * t.fnomin]
    fz_arg = ",".join("%.6g" % f for f in fz_list)
    rc, out, err = tire(os.path.join(SRC, rel), "--fz", fz_arg, "--kappa", "-0.5:0.05:0.5",
                        "--alpha", "-0.4:0.04:0.4")
    check(rc == 0, "%s: tvsim tire exit %d: %s" % (rel, rc, err))
    if rc:
        return
    rows_ = csv_rows(out)
    check(len(rows_) == 4 * 21 * 21, "%s: %d rows" % (rel, len(rows_)))
    # Order: fz outermost, then kappa, then alpha.
    order = all(rows_[i][0] == float("%.6g" % fz_list[i // 441]) for i in range(len(rows_)))
    check(order and rows_[1][2] > rows_[0][2] and rows_[21][1] > rows_[0][1],
          "%s: row order fz, kappa, alpha" % rel)
    worst = 0.0
    bad = 0
    for fz, k, a, fx, fy in rows_:
        rx, ry, _, _ = forces(t, k, a, fz, combined=(k != 0 and a != 0))
        worst = max(worst, abs(fx - rx), abs(fy - ry))
        if not (close(fx, rx) and close(fy, ry)):
            bad += 1
            if bad <= 3:
                print("  %s fz=%g kappa=%g alpha=%g: tvsim (%g, %g), reference (%g, %g)"
                      % (rel, fz, k, a, fx, fy, rx, ry))
    record("%s: %d points against the reference" % (os.path.basename(rel), len(rows_)),
           "|dF| <= 1e-6 |F|", "max |dF| %.2g N" % worst, bad == 0)
    # JSON carries the same numbers.
    rc, out, err = tire(os.path.join(SRC, rel), "--kappa", "0:0.1:0.2", "--alpha", "0.1",
                        "--format", "json")
    ok = rc == 0
    if ok:
        d = json.loads(out)
        ok = d["columns"] == ["fz", "kappa", "alpha", "fx", "fy"] and len(d["data"]) == 3 and \
            d["units"] == ["N", "1", "rad", "N", "N"] and d["data"][0][0] == t.fnomin
        for fz, k, a, fx, fy in d["data"]:
            rx, ry, _, _ = forces(t, k, a, fz, combined=(k != 0 and a != 0))
            ok = ok and close(fx, rx) and close(fy, ry)
    check(ok, "%s: JSON output" % rel)


def properties(rel, t):
    name = os.path.basename(rel)
    path = os.path.join(SRC, rel)
    fz = t.fnomin
    _, _, kxk, kya = forces(t, 0.0, 0.0, fz, False)
    fz0 = t.fnomin * t.lfzo
    dfz = (fz - fz0) / fz0
    # Slopes at the curve centre, by differences of the CLI's own numbers.
    shx = (t.phx1 + t.phx2 * dfz) * t.lhx
    h = 1e-4
    rc, out, _ = tire(path, "--kappa", "%.12g:%.12g:%.12g" % (-shx - h, h, -shx + h))
    r = csv_rows(out)
    got = (r[2][3] - r[0][3]) / (2 * h)
    record("%s: dFx/dkappa at zero slip (N)" % name, "Kxk = %.6g" % kxk, "%.6g" % got,
           abs(got - kxk) <= 1e-3 * abs(kxk))
    shy = (t.phy1 + t.phy2 * dfz) * t.lhy
    a0 = math.atan(-shy)
    rc, out, _ = tire(path, "--alpha", "%.12g:%.12g:%.12g" % (a0 - h, h, a0 + h))
    r = csv_rows(out)
    got = (r[2][4] - r[0][4]) / (2 * h) * math.cos(a0) ** 2
    record("%s: dFy/dalpha at zero slip (N/rad)" % name, "Kya = %.6g" % kya, "%.6g" % got,
           abs(got - kya) <= 1e-3 * abs(kya))
    # Peak force about mu F_z at FNOMIN.
    dpi = 0.0 if t.mf52 else (t.inflpres - t.nompres) / t.nompres
    mux = (t.pdx1 + t.pdx2 * dfz) * (1 + t.ppx3 * dpi + t.ppx4 * dpi ** 2) * t.lmux
    muy = (t.pdy1 + t.pdy2 * dfz) * (1 + t.ppy3 * dpi + t.ppy4 * dpi ** 2) * t.lmuy
    rc, out, _ = tire(path, "--kappa", "0:0.0005:1")
    px = max(row[3] for row in csv_rows(out))
    record("%s: peak Fx / Fz at FNOMIN" % name, "mu_x = %.4f" % mux, "%.4f" % (px / fz),
           abs(px / fz - mux) <= 0.01 * mux)
    rc, out, _ = tire(path, "--alpha", "-0.5:0.0005:0.5")
    r = csv_rows(out)
    py = 0.5 * (max(row[4] for row in r) - min(row[4] for row in r))
    record("%s: peak |Fy| / Fz at FNOMIN" % name, "mu_y = %.4f" % muy, "%.4f" % (py / fz),
           abs(py / fz - muy) <= 0.02 * muy)
    # Combined slip reduces both forces; equal to pure slip on the axes.
    rc, out, _ = tire(path, "--kappa", "-0.3:0.05:0.3", "--alpha", "-0.3:0.05:0.3")
    grid = {(round(k, 6), round(a, 6)): (fx, fy) for _, k, a, fx, fy in csv_rows(out)}
    reduced = axes = True
    for (k, a), (fx, fy) in grid.items():
        fx0, _ = grid[(k, 0.0)]
        _, fy0 = grid[(0.0, a)]
        if abs(k) >= 0.05 and abs(a) >= 0.05:
            reduced &= abs(fx) < abs(fx0) and abs(fy) < abs(fy0)
        p = forces(t, k, a, fz, False)
        if a == 0.0:
            axes &= close(fx, p[0])
        if k == 0.0:
            axes &= close(fy, p[1])
    record("%s: combined |Fx|, |Fy| < pure (|kappa|, |alpha| >= 0.05)" % name, "all 144",
           "all" if reduced else "not all", reduced)
    record("%s: combined on the axes = pure" % name, "equal", "equal" if axes else "differ", axes)
    record("%s: sign of Fy at alpha = +0.05 (PKY1 %g)" % (name, t.pky1), "< 0",
           "%.4g" % grid[(0.0, 0.05)][1], grid[(0.0, 0.05)][1] < 0)


def cli_errors():
    bad = os.path.join(SRC, "tests/data/tir_bad/001_not_a_number.tir")
    rc, out, err = tire(bad)
    check(rc == 2 and "001_not_a_number.tir:19: PDY1: not a number" in err,
          "bad file exits 2 with line and keyword: %d %s" % (rc, err))
    good = os.path.join(SRC, FILES[0])
    for args in (["--kappa", "0.3:0.1:0.1"], ["--kappa", "0:0:1"], ["--alpha", "x"],
                 ["--fz", "-1"], ["--fz", ""], ["--format", "xml"], ["--frob"],
                 ["--kappa", "0:1e-9:1"], ["--alpha", "-2:0.1:0"]):
        rc, out, err = tire(good, *args)
        check(rc == 2 and err, "tvsim tire %s: exit %d" % (" ".join(args), rc))
    rc, out, err = subprocess.run([TVSIM, "tire"], capture_output=True, text=True).returncode, \
        "", ""
    check(rc == 2, "tvsim tire with no file exits 2")
    rc, out, err = tire(os.path.join(SRC, "no_such.tir"))
    check(rc == 2 and "cannot open" in err, "missing file exits 2")
    # Defaults: one row at FNOMIN, zero slips.
    rc, out, err = tire(good)
    r = csv_rows(out)
    check(rc == 0 and len(r) == 1 and r[0][:3] == (4000.0, 0.0, 0.0), "defaults: %s" % out)


def embedded_copies():
    tyres = {open(os.path.join(SRC, "scenarios/tyres", f)).read(): f
             for f in os.listdir(os.path.join(SRC, "scenarios/tyres")) if f.endswith(".tir")}
    found = 0
    for f in sorted(os.listdir(os.path.join(SRC, "scenarios"))):
        if not f.endswith(".json"):
            continue
        doc = json.load(open(os.path.join(SRC, "scenarios", f)))
        veh = doc.get("vehicle") if isinstance(doc.get("vehicle"), dict) else {}
        for key in ("tire", "tire_front", "tire_rear"):
            tir = (veh.get(key) or {}).get("tir")
            if tir is None:
                continue
            found += 1
            check(tir in tyres, "%s /vehicle/%s/tir is not a copy of a scenarios/tyres file" % (f, key))
    check(found >= 2, "bundled scenarios with an example tyre: %d" % found)


for rel in FILES:
    t = Tyre(os.path.join(SRC, rel))
    compare_grid(rel, t)
    if "mm_kn" not in rel:
        properties(rel, t)
cli_errors()
embedded_copies()
if TABLE:
    print("| quantity | expected | got | |")
    print("|---|---|---|---|")
    for r in rows:
        print("| %s | %s | %s | %s |" % r)
print("%d passed, %d failed" % (passed, failed))
sys.exit(1 if failed else 0)
