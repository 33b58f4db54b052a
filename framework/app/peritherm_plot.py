#!/usr/bin/env python3
"""Pictures of Peritherm results with matplotlib (docs/output.md, "Pictures").

`peritherm plot ...` runs this script (framework/app/plot.cpp finds it next to the
executable, or in ../share/peritherm/, and a Python 3 that has numpy, h5py and
matplotlib). It can also be run directly with the same arguments:

  peritherm_plot.py RESULT.h5 [--step K] [-o DIR]
      DIR/damage.png        damage map of step K (x, y in mm, colour bar), the crack
                            path of /crack/path (when K is the last output step), the
                            crack tip of /crack/tip_history at K and the cold front
      DIR/velocity_lic.png  the "velocity" u(K) - u(K-1) (Sect. 4.1) as line integral
                            convolution (Sect. 4.6), coloured by |v|
      DIR/tip_history.png   crack-tip x, cold-front x and z_tip = x_tip - x_front
                            against the step (/crack/tip_history)
  peritherm_plot.py --panel A.h5 B.h5 ... -o panel.png [--step K] [--labels a,b,...]
      the damage maps of several runs in one figure, one colour scale
  peritherm_plot.py --phase-diagram sweep.csv [-o phase_diagram.png] [--x KEY] [--y KEY]
      crack type over two swept parameters with the markers of the paper's Fig. 6
  peritherm_plot.py --check
      print the interpreter and the module versions

Exit codes: 0 done, 1 failure (a file that cannot be read, a picture that cannot be
written), 2 usage error, 3 numpy, h5py or matplotlib is missing (the message names
the Debian packages; PERITHERM_PLOT_QUIET_MISSING=1 silences it for plot.cpp, which
then tries the next interpreter). A picture is written to a temporary file in the
target folder and renamed over the name, so a failed write leaves no partial file.
"""

import argparse
import csv
import math
import os
import re
import sys
import tempfile
import textwrap

EXIT_FAIL, EXIT_USAGE, EXIT_MISSING = 1, 2, 3
PACKAGES = {"numpy": "python3-numpy", "h5py": "python3-h5py", "matplotlib": "python3-matplotlib"}


class Failure(Exception):
    """A run failure (exit 1): the message is printed as 'plot: <message>'."""


def need_modules(names):
    """Imports the modules or exits with EXIT_MISSING, naming the Debian packages."""
    missing = []
    for n in names:
        try:
            __import__(n)
        except Exception as e:  # ImportError, or a broken installation
            missing.append((n, str(e)))
    if not missing:
        return
    if not os.environ.get("PERITHERM_PLOT_QUIET_MISSING"):
        mods = ", ".join(n for n, _ in missing)
        pk = " ".join(PACKAGES[n] for n, _ in missing)
        sys.stderr.write(
            "plot: %s (%s) cannot import %s (%s); install the Debian packages: apt-get install %s\n"
            % (sys.executable, sys.version.split()[0], mods, "; ".join(e for _, e in missing), pk))
    sys.exit(EXIT_MISSING)


# ----------------------------------------------------------------------------
# Files

def save(fig, path):
    """Writes fig to path through a temporary file in the same folder + rename."""
    import matplotlib.pyplot as plt
    d = os.path.dirname(os.path.abspath(path))
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=d)
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=fig.dpi)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600
        os.replace(tmp, path)
        tmp = None
    except OSError as e:
        raise Failure("cannot write %s: %s" % (path, e.strerror or e))
    finally:
        plt.close(fig)
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return path


class Result:
    """One results file (docs/output.md, "Layout of results.h5")."""

    def __init__(self, path):
        import h5py
        import numpy as np
        if not os.path.exists(path):
            raise Failure("no such results file: " + path)
        try:
            self.f = h5py.File(path, "r")
        except OSError as e:
            raise Failure("%s: cannot open as HDF5: %s" % (path, e))
        self.path = path
        f = self.f
        if "grid" not in f:
            raise Failure(path + ": no /grid group (not a Peritherm results file?)")
        a = f["grid"].attrs
        try:
            self.nx, self.ny = int(a["nx"]), int(a["ny"])
            self.dx, self.x0, self.y0 = float(a["dx"]), float(a["x0"]), float(a["y0"])
        except KeyError as e:
            raise Failure("%s: /grid has no attribute %s" % (path, e))
        if self.nx <= 0 or self.ny <= 0 or not self.dx > 0:
            raise Failure(path + ": /grid attributes describe an empty grid")
        self.N = self.nx * self.ny
        self.steps = sorted(f["steps"].keys()) if "steps" in f else []
        if not self.steps:
            raise Failure(path + ": no output steps under /steps")
        # extent of the plate in mm: node (i, j) covers [x0 + i dx, x0 + (i+1) dx]
        self.extent_mm = [1e3 * self.x0, 1e3 * (self.x0 + self.nx * self.dx),
                          1e3 * self.y0, 1e3 * (self.y0 + self.ny * self.dx)]
        crack = f["crack"].attrs if "crack" in f else {}
        self.crack = {k: crack[k] for k in crack}
        for k, v in list(self.crack.items()):
            if isinstance(v, bytes):
                self.crack[k] = v.decode()
            elif isinstance(v, np.ndarray) and v.size == 1:
                self.crack[k] = v.item()
        self.threshold = float(self.crack.get("threshold", 0.35))

    def step_name(self, step):
        if step is None:
            return self.steps[-1]
        name = "%06d" % step
        if name not in self.steps:
            have = ", ".join(self.steps[:12]) + (", ... " + self.steps[-1] if len(self.steps) > 12 else "")
            raise Failure("%s: no output step %d (steps in the file: %s)" % (self.path, step, have))
        return name

    def field(self, sname, name, comps=1):
        import numpy as np
        key = "steps/%s/%s" % (sname, name)
        if key not in self.f:
            return None
        v = np.asarray(self.f[key][...], dtype=float)
        if v.size != comps * self.N:
            raise Failure("%s: /%s has %d values for %d nodes" % (self.path, key, v.size, self.N))
        if comps == 1:
            return v.reshape(self.ny, self.nx)
        return v.reshape(self.ny, self.nx, comps)  # rows [vx, vy] per node (n = j nx + i)

    def step_attr(self, sname, name):
        a = self.f["steps/" + sname].attrs
        return float(a[name]) if name in a else float("nan")

    def tip_history(self):
        import numpy as np
        g = "crack/tip_history"
        if g + "/step" not in self.f or g + "/tip_x" not in self.f:
            return None
        h = {k: np.asarray(self.f[g + "/" + k][...]) for k in ("step", "tip_x", "tip_y", "front", "tip_z")
             if g + "/" + k in self.f}
        return h

    def paths(self):
        """The crack chains of /crack/path (m): [(name, x, y)], main first."""
        import numpy as np
        if "crack/path" not in self.f:
            return []
        out = []
        for name in sorted(self.f["crack/path"].keys(), key=lambda n: (n != "main", n)):
            v = np.asarray(self.f["crack/path/" + name][...], dtype=float).reshape(-1, 2)
            out.append((name, v[:, 0], v[:, 1]))
        return out


def out_path(d, name):
    return os.path.join(d, name) if d else name


# ----------------------------------------------------------------------------
# Damage map

def damage_cmap():
    from matplotlib.colors import LinearSegmentedColormap
    # white (D = 0) -> yellow -> orange -> red-brown -> near black (D = 1)
    anchors = [(255, 255, 255), (255, 247, 200), (254, 227, 145), (254, 196, 79), (254, 153, 41),
               (236, 112, 20), (204, 76, 2), (140, 45, 4), (40, 10, 5)]
    return LinearSegmentedColormap.from_list("peritherm_damage", [tuple(c / 255 for c in a) for a in anchors])


def crack_title(r, last):
    """Crack type etc. from the /crack attributes (they describe the final step)."""
    c = r.crack
    if not last or "type" not in c:
        return ""
    s = str(c["type"])
    if s == "oscillating":
        s += ", wavelength %.2f mm, amplitude %.2f mm" % (1e3 * float(c.get("wavelength", math.nan)),
                                                      1e3 * float(c.get("amplitude", math.nan)))
    if int(c.get("branches", 0)) > 1:
        s += ", %d branches" % int(c["branches"])
    if "tip_x" in c and math.isfinite(float(c["tip_x"])):
        s += ", tip x = %.2f mm" % (1e3 * float(c["tip_x"]))
    return s


def draw_damage(ax, r, sname, legend=True):
    """Damage map of step sname on ax with path, tip and front; returns the image (for a colour bar)."""
    import numpy as np
    D = r.field(sname, "damage")
    if D is None:
        return None
    im = ax.imshow(D, origin="lower", extent=r.extent_mm, cmap=damage_cmap(), vmin=0, vmax=1,
                   interpolation="nearest", aspect="equal")
    last = sname == r.steps[-1]
    k = int(sname)
    if last:
        for q, (name, x, y) in enumerate(r.paths()):
            ax.plot(1e3 * x, 1e3 * y, color="#0096ff" if q == 0 else "#9b3cff", lw=1.4,
                    label=("crack path (/crack/path)" if q == 0 else
                           ("branches" if q == 1 else None)))
    h = r.tip_history()
    if h is not None and "step" in h:
        sel = np.nonzero(h["step"] == k)[0]
        if sel.size and "tip_y" in h and np.isfinite(h["tip_x"][sel[-1]]):
            ax.plot(1e3 * h["tip_x"][sel[-1]], 1e3 * h["tip_y"][sel[-1]], marker="o", ms=5, mfc="none",
                    mec="#0050c8", mew=1.5, ls="none", label="crack tip (tip history)")
    xf = r.step_attr(sname, "front")
    x_lo, x_hi, y_lo, y_hi = r.extent_mm
    if math.isfinite(xf):
        xf_mm = 1e3 * xf
        if x_lo <= xf_mm <= x_hi:
            ax.axvline(xf_mm, color="#1e5ac8", ls="--", lw=1.2, label="cold front")
        else:
            ax.annotate("cold front at x = %.2f mm" % xf_mm, xy=(0.01, 0.03), xycoords="axes fraction",
                        fontsize=8, color="#1e5ac8")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    return im


def figure_for_plate(r, width_in=10.0, extra_h=1.3):
    import matplotlib.pyplot as plt
    aspect = (r.ny / r.nx) if r.nx else 1.0
    h = max(2.6, min(12.0, width_in * 0.82 * aspect + extra_h))
    return plt.figure(figsize=(width_in, h), dpi=150, layout="constrained")


def plot_damage(r, sname, path):
    fig = figure_for_plate(r)
    ax = fig.add_subplot(111)
    im = draw_damage(ax, r, sname)
    t = crack_title(r, sname == r.steps[-1])
    ax.set_title("damage D (Eq. 11), step %d%s" % (int(sname), (": " + t) if t else ""), fontsize=10)
    fig.colorbar(im, ax=ax, label="damage D", fraction=0.03, pad=0.02)
    return save(fig, path)


# ----------------------------------------------------------------------------
# Line integral convolution (Cabral & Leedom 1993; paper Sect. 4.6)

def bilinear(F, gi, gj):
    """F (ny, nx[, c]) at grid-index coordinates (gi, gj) (node (i, j) at integers), clamped."""
    import numpy as np
    ny, nx = F.shape[0], F.shape[1]
    gi = np.clip(gi, 0.0, nx - 1.0)
    gj = np.clip(gj, 0.0, ny - 1.0)
    i = np.minimum(gi.astype(np.int64), max(0, nx - 2))
    j = np.minimum(gj.astype(np.int64), max(0, ny - 2))
    fx = gi - i if nx > 1 else np.zeros_like(gi)
    fy = gj - j if ny > 1 else np.zeros_like(gj)
    i1 = np.minimum(i + 1, nx - 1)
    j1 = np.minimum(j + 1, ny - 1)
    if F.ndim == 3:
        fx = fx[..., None]
        fy = fy[..., None]
    return (1 - fy) * ((1 - fx) * F[j, i] + fx * F[j, i1]) + fy * ((1 - fx) * F[j1, i] + fx * F[j1, i1])


def lic_texture(V, width, height, steps=20, step_px=1.0, hann=True, seed=12345):
    """LIC of white noise along V (ny, nx, 2), on a width x height image covering the grid.

    Returns (height, width) floats, row 0 = the bottom of the plate (y = y0), not
    contrast-stretched. For every pixel the streamline through its centre is followed
    `steps` steps of `step_px` pixels each way: RK2 (midpoint) on the bilinearly
    interpolated field normalised to unit speed in pixel coordinates, stopped at the
    border or where |v| <= 1e-12 max|v|. The value is the Hann-weighted
    (w(s) = (1 + cos(pi s / (steps + 1))) / 2) mean of a uniform [0, 1) noise texture
    (fixed seed) along it. All pixels advance together: the field is one complex
    array vx + i vy (one gather gives both components), the pixels still going are
    kept as index arrays.
    """
    import numpy as np
    ny, nx = V.shape[0], V.shape[1]
    V = np.where(np.isfinite(V), V, 0.0)
    sx, sy = nx / width, ny / height  # pixel -> grid index units
    vmax = float(np.max(np.hypot(V[..., 0], V[..., 1]))) if V.size else 0.0
    thr = 1e-12 * vmax / max(sx, sy)
    Z = V[..., 0] / sx + 1j * (V[..., 1] / sy)  # the field in pixels (per unit of the field)
    # at least 2 x 2 nodes, so that the bilinear cell (i, i+1) x (j, j+1) always exists
    Z = np.pad(Z, ((0, 1 if ny == 1 else 0), (0, 1 if nx == 1 else 0)), mode="edge")
    NX = Z.shape[1]
    Z = Z.ravel().astype(np.complex64)
    noise = np.random.default_rng(seed).random(height * width).astype(np.float32)
    w = [0.5 * (1 + math.cos(math.pi * s / (steps + 1))) if hann else 1.0 for s in range(steps + 1)]
    X, Y = np.meshgrid(np.arange(width, dtype=np.float32) + 0.5, np.arange(height, dtype=np.float32) + 0.5)
    X, Y = X.ravel(), Y.ravel()
    total = (w[0] * noise).astype(np.float64)
    wsum = np.full(X.shape, w[0])
    gmax_i, gmax_j = np.float32(nx - 1), np.float32(ny - 1)
    sxf, syf = np.float32(sx), np.float32(sy)

    def direction(px, py):
        gi = np.clip(px * sxf - 0.5, 0, gmax_i)
        gj = np.clip(py * syf - 0.5, 0, gmax_j)
        i = np.minimum(gi.astype(np.int32), NX - 2)
        j = np.minimum(gj.astype(np.int32), Z.size // NX - 2)
        fx, fy = gi - i, gj - j
        k = j * NX + i
        u = (1 - fy) * ((1 - fx) * Z[k] + fx * Z[k + 1]) + fy * ((1 - fx) * Z[k + NX] + fx * Z[k + NX + 1])
        m = np.abs(u)
        ok = m > thr
        return u / np.where(ok, m, 1), ok

    for sgn in (1.0, -1.0):
        idx = np.arange(X.size)  # pixels whose streamline is still going
        px, py = X.copy(), Y.copy()
        h = np.float32(sgn * step_px)
        for s in range(1, steps + 1):
            d1, ok1 = direction(px, py)
            d2, ok2 = direction(px + 0.5 * h * d1.real, py + 0.5 * h * d1.imag)
            qx, qy = px + h * d2.real, py + h * d2.imag
            ix, iy = np.floor(qx).astype(np.int32), np.floor(qy).astype(np.int32)
            keep = ok1 & ok2 & (ix >= 0) & (iy >= 0) & (ix < width) & (iy < height)
            if not keep.all():
                idx, qx, qy, ix, iy = idx[keep], qx[keep], qy[keep], ix[keep], iy[keep]
            if idx.size == 0:
                break
            px, py = qx, qy
            total[idx] += w[s] * noise[iy * width + ix]
            wsum[idx] += w[s]
    return (total / wsum).reshape(height, width)


def picture_scale(nx, max_width=1600, max_scale=8):
    return max(1, min(max_scale, max_width // max(1, nx)))


def velocity_rgb(r, V, D, scale):
    """RGB image (H, W, 3), row 0 at the bottom, and v_ref: viridis(|v| / v_ref) times the
    contrast-stretched LIC luminance (0.25 + 0.75 L, L = 0.5 + (t - mean) / (4 sigma));
    nodes with D >= threshold dark grey."""
    import numpy as np
    from matplotlib import colormaps
    W, H = r.nx * scale, r.ny * scale
    T = lic_texture(V, W, H)
    mean, sd = float(T.mean()), float(T.std())
    L = np.clip(0.5 + (T - mean) / (4 * sd), 0, 1) if sd > 0 else np.full(T.shape, 0.5)
    mag = np.hypot(V[..., 0], V[..., 1]).ravel()
    mag = mag[np.isfinite(mag)]
    vref = 0.0
    if mag.size:
        vref = float(np.sort(mag)[int(0.99 * (mag.size - 1))])
        if not vref > 0:
            vref = float(mag.max())
    X, Y = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    U = bilinear(np.where(np.isfinite(V), V, 0.0), X * r.nx / W - 0.5, Y * r.ny / H - 0.5)
    t = np.hypot(U[..., 0], U[..., 1]) / vref if vref > 0 else np.zeros((H, W))
    rgb = colormaps["viridis"](np.clip(t, 0, 1))[..., :3] * (0.25 + 0.75 * L)[..., None]
    if D is not None:
        i = np.minimum(r.nx - 1, ((np.arange(W) + 0.5) * r.nx / W).astype(np.int64))
        j = np.minimum(r.ny - 1, ((np.arange(H) + 0.5) * r.ny / H).astype(np.int64))
        cracked = D[j[:, None], i[None, :]] >= r.threshold
        rgb[cracked] = 40 / 255
    return rgb, vref


def plot_velocity(r, sname, path):
    import matplotlib.cm as cm
    from matplotlib.colors import Normalize
    V = r.field(sname, "velocity", 2)
    if V is None:
        return None
    D = r.field(sname, "damage")
    rgb, vref = velocity_rgb(r, V, D, picture_scale(r.nx))
    fig = figure_for_plate(r)
    ax = fig.add_subplot(111)
    ax.imshow(rgb, origin="lower", extent=r.extent_mm, interpolation="nearest", aspect="equal")
    xf = r.step_attr(sname, "front")
    if math.isfinite(xf) and r.extent_mm[0] <= 1e3 * xf <= r.extent_mm[1]:
        ax.axvline(1e3 * xf, color="white", ls="--", lw=1.0, label="cold front")
        ax.legend(loc="upper right", fontsize=7, framealpha=0.7)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("\"velocity\" u(%d) - u(%d-1), line integral convolution; cracked nodes (D >= %.2g) dark grey"
                 % (int(sname), int(sname), r.threshold), fontsize=10)
    sm = cm.ScalarMappable(norm=Normalize(0, 1e6 * vref if vref > 0 else 1), cmap="viridis")
    fig.colorbar(sm, ax=ax, fraction=0.03, pad=0.02,
                 label="|v| (\u00b5m per step), clipped at the 99th percentile")
    return save(fig, path)


# ----------------------------------------------------------------------------
# Tip history

def plot_tip_history(r, path):
    import matplotlib.pyplot as plt
    import numpy as np
    h = r.tip_history()
    if h is None:
        return None
    st = h["step"].astype(float)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), dpi=150, sharex=True, layout="constrained",
                                 gridspec_kw={"height_ratios": [2, 1]})
    a1.plot(st, 1e3 * h["tip_x"], color="#c81e1e", lw=1.6, label="crack tip x")
    if "front" in h:
        a1.plot(st, 1e3 * h["front"], color="#1e5ac8", lw=1.2, ls="--", label="cold front x")
    a1.set_ylabel("x (mm)")
    a1.set_title("crack tip and cold front (/crack/tip_history)", fontsize=10)
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    z = h["tip_z"] if "tip_z" in h else (h["tip_x"] - h["front"] if "front" in h else None)
    if z is not None:
        a2.plot(st, 1e3 * z, color="#555555", lw=1.2)
    a2.axhline(0, color="black", lw=0.6)
    a2.set_ylabel("z_tip = x_tip - x_front (mm)")
    a2.set_xlabel("step")
    a2.grid(alpha=0.3)
    if st.size == 0:
        a1.text(0.5, 0.5, "no tip records", transform=a1.transAxes, ha="center")
    return save(fig, path)


def cmd_result(args):
    need_modules(["numpy", "h5py", "matplotlib"])
    r = Result(args.files[0])
    sname = r.step_name(args.step)
    d = args.output if args.output is not None else os.path.dirname(args.files[0])
    if d:
        try:
            os.makedirs(d, exist_ok=True)
        except OSError as e:
            raise Failure("cannot create %s: %s" % (d, e.strerror or e))
    written = []
    for name, fn, what in (("damage.png", lambda p: plot_damage(r, sname, p), "no damage field in step"),
                           ("velocity_lic.png", lambda p: plot_velocity(r, sname, p), "no velocity field in step"),
                           ("tip_history.png", lambda p: plot_tip_history(r, p),
                            "no /crack/tip_history (run without analysis `crack`)")):
        w = fn(out_path(d, name))
        if w:
            written.append(w)
            print(w)
        else:
            sys.stderr.write("plot: %s %s; %s not written\n" % (what, sname if "step" in what else "", name))
    if not written:
        raise Failure(args.files[0] + ": nothing to draw")
    return 0


# ----------------------------------------------------------------------------
# Panel of several runs

def cmd_panel(args):
    need_modules(["numpy", "h5py", "matplotlib"])
    import matplotlib.pyplot as plt
    if not args.output:
        raise Failure("--panel needs -o PANEL.png")
    runs = [Result(p) for p in args.files]
    labels = args.labels.split(",") if args.labels else None
    if labels is not None and len(labels) != len(runs):
        raise Failure("--labels has %d names for %d files" % (len(labels), len(runs)))
    n = len(runs)
    aspect = max(r.ny / r.nx for r in runs)
    cols = args.columns or (1 if aspect < 0.5 and n <= 6 else min(n, 3))
    rows = int(math.ceil(n / cols))
    fw = 5.2 * cols if cols > 1 else 9.0
    ph = fw / cols * 0.85 * aspect + 0.7
    fig, axes = plt.subplots(rows, cols, figsize=(fw + 0.8, max(2.5, rows * ph + 0.4)), dpi=150, squeeze=False,
                             layout="constrained")
    im = None
    for q, r in enumerate(runs):
        ax = axes[q // cols][q % cols]
        sname = r.step_name(args.step)
        im = draw_damage(ax, r, sname, legend=(q == 0)) or im
        name = labels[q] if labels else os.path.splitext(os.path.basename(r.path))[0]
        t = crack_title(r, sname == r.steps[-1])
        title = "%s, step %d%s" % (name, int(sname), (": " + t) if t else "")
        if cols > 1:   # a column is about 5 inches wide: long titles would run into the next panel's
            title = "\n".join(textwrap.wrap(title, 62))
        ax.set_title(title, fontsize=9)
    for q in range(n, rows * cols):
        axes[q // cols][q % cols].axis("off")
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), label="damage D", fraction=0.025, pad=0.02)
    print(save(fig, args.output))
    return 0


# ----------------------------------------------------------------------------
# Phase diagram (paper Fig. 6 markers)

# type -> (marker, colour, filled, label). The paper: (inverted filled triangle) no crack
# growth, (filled diamond) straight, (+) oscillating, (x) branched. `irregular` (the
# analysis' fifth class) and failed/missing cases have no paper marker.
MARKERS = {
    "none": ("v", "#404040", True, "no crack growth"),
    "straight": ("D", "#1f4e9c", True, "straight"),
    "oscillating": ("+", "#1a9641", False, "oscillating"),
    "branched": ("x", "#d7301f", False, "branched"),
    "irregular": ("o", "#8c6d31", False, "irregular"),
    "": ("$?$", "#999999", False, "no result"),
}


def parse_value(s):
    """'3 mm' -> (3.0, 'mm'); '181' -> (181.0, ''); other -> (None, '')."""
    m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s].*?)?\s*", s)
    if not m:
        return None, ""
    return float(m.group(1)), (m.group(2) or "")


def axis_values(vals):
    """Positions and tick labels for a column: numeric when every value is a number with one
    common unit (or none), else categorical in order of first appearance."""
    parsed = [parse_value(v) for v in vals]
    units = {u for _, u in parsed}
    if all(x is not None for x, _ in parsed) and len(units) == 1:
        return [x for x, _ in parsed], units.pop(), None
    cats = []
    for v in vals:
        if v not in cats:
            cats.append(v)
    return [float(cats.index(v)) for v in vals], "", cats


def cmd_phase(args):
    need_modules(["numpy", "matplotlib"])
    import matplotlib.pyplot as plt
    path = args.phase_diagram
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as e:
        raise Failure("cannot read %s: %s" % (path, e.strerror or e))
    if len(rows) < 2:
        raise Failure(path + ": no cases (a header and at least one row are needed)")
    head = [h.strip() for h in rows[0]]
    if "crack.type" not in head:
        raise Failure(path + ": no crack.type column (columns: " + ", ".join(head) + ")")
    ti = head.index("crack.type")
    params = head[:ti]
    xk = args.x or (params[0] if params else None)
    yk = args.y or (params[1] if len(params) > 1 else None)
    for k in (xk, yk):
        if k is None or k not in head:
            raise Failure("%s: a phase diagram needs two parameter columns before crack.type; got %s"
                          % (path, ", ".join(params) or "none"))
    xi, yi = head.index(xk), head.index(yk)
    data = [r for r in rows[1:] if len(r) > max(xi, yi, ti)]
    xs, xunit, xcats = axis_values([r[xi].strip() for r in data])
    ys, yunit, ycats = axis_values([r[yi].strip() for r in data])
    types = [r[ti].strip().strip('"') for r in data]
    fig, ax = plt.subplots(figsize=(7.5, 5.5), dpi=150, layout="constrained")
    for t in list(MARKERS) + sorted({t for t in types if t not in MARKERS}):
        sel = [q for q, tt in enumerate(types) if tt == t]
        if not sel:
            continue
        mk, col, filled, lab = MARKERS.get(t, ("s", "#000000", False, t))
        kw = dict(marker=mk, s=90, label="%s (%d)" % (lab, len(sel)), zorder=3)
        if filled or mk.startswith("$"):
            kw.update(color=col)
        elif mk in ("+", "x"):  # line markers, as the paper's
            kw.update(color=col, linewidths=2.2, s=110)
        else:  # open
            kw.update(facecolors="none", edgecolors=col, linewidths=1.5)
        ax.scatter([xs[q] for q in sel], [ys[q] for q in sel], **kw)
    if xcats:
        ax.set_xticks(range(len(xcats)))
        ax.set_xticklabels(xcats)
    if ycats:
        ax.set_yticks(range(len(ycats)))
        ax.set_yticklabels(ycats)
    ax.set_xlabel(xk + (" (%s)" % xunit if xunit else ""))
    ax.set_ylabel(yk + (" (%s)" % yunit if yunit else ""))
    ax.margins(0.12)
    ax.grid(alpha=0.3)
    ax.set_title("crack type (markers of the paper's Fig. 6), %d cases" % len(data), fontsize=10)
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    out = args.output or os.path.join(os.path.dirname(path), "phase_diagram.png")
    print(save(fig, out))
    return 0


def cmd_check():
    need_modules(["numpy", "h5py", "matplotlib"])
    import h5py
    import matplotlib
    import numpy
    print("python: %s (%s)" % (sys.executable, sys.version.split()[0]))
    print("numpy %s, h5py %s, matplotlib %s" % (numpy.__version__, h5py.__version__, matplotlib.__version__))
    print("script: " + os.path.abspath(__file__))
    return 0


def main(argv):
    p = argparse.ArgumentParser(
        prog="peritherm plot",
        description="Pictures of a results file (damage.png, velocity_lic.png, tip_history.png), a panel of "
                    "several runs, or a sweep's phase diagram.")
    p.add_argument("files", nargs="*", metavar="RESULT.h5")
    p.add_argument("--step", type=int, help="output step to draw (default: the last one in each file)")
    p.add_argument("-o", "--output", help="folder for the pictures (default: the results file's folder); "
                                          "with --panel or --phase-diagram: the PNG file")
    p.add_argument("--panel", action="store_true", help="the damage maps of all RESULT.h5 files in one figure")
    p.add_argument("--labels", help="--panel: comma-separated titles, one per file (default: file names)")
    p.add_argument("--columns", type=int, help="--panel: number of columns (default: 1 for long plates)")
    p.add_argument("--phase-diagram", metavar="CSV", help="crack type over two parameters of a sweep.csv")
    p.add_argument("--x", help="--phase-diagram: parameter column on the x axis (default: the first)")
    p.add_argument("--y", help="--phase-diagram: parameter column on the y axis (default: the second)")
    p.add_argument("--check", action="store_true", help="print the interpreter and module versions")
    args = p.parse_args(argv)
    if args.step is not None and args.step < 0:
        p.error("--step needs a non-negative integer")
    if args.columns is not None and args.columns < 1:
        p.error("--columns needs a positive integer")
    modes = sum([bool(args.panel), args.phase_diagram is not None, bool(args.check)])
    if modes > 1:
        p.error("--panel, --phase-diagram and --check exclude each other")
    try:
        if args.check:
            return cmd_check()
        if args.phase_diagram is not None:
            if args.files:
                p.error("--phase-diagram takes a CSV, not results files")
            return cmd_phase(args)
        if not args.files:
            p.error("no results file given")
        if args.panel:
            return cmd_panel(args)
        if len(args.files) > 1:
            p.error("more than one results file given (%s); use --panel to draw several" % ", ".join(args.files))
        return cmd_result(args)
    except Failure as e:
        sys.stderr.write("plot: %s\n" % e)
        return EXIT_FAIL
    except (OSError, KeyError, ValueError) as e:  # h5py/numpy on a damaged or unexpected file
        sys.stderr.write("plot: %s: %s\n" % (type(e).__name__, e))
        return EXIT_FAIL


if __name__ == "__main__":
    try:
        import matplotlib
        matplotlib.use("Agg")
    except Exception:
        pass  # reported by need_modules with the package names
    sys.exit(main(sys.argv[1:]))
