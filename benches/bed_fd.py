#!/usr/bin/env python3
"""The exact conduction of a packed bed of spheres, by finite volumes on the bed's own geometry.

A slab of a thermobed sphere packing (`Export(file:)`, columns `id x y z radius`), periodic in x and
y with the box's width, between two isothermal planes z = z_lo (T = 1) and z = z_hi (T = 0), is
solved for the steady heat equation with k_f = 1 in the gas and k_s = kappa in the spheres:

* cell-centred finite volumes on a uniform grid of n cells per diameter; each face's conductance
  from s x s sample lines through it, along each line the exact solid length between the two cell
  centres (solid and gas in series along a line, lines in parallel), so that a thin gas gap between
  two spheres keeps its true width however coarse the grid;
* AMG-preconditioned CG (pyamg) to a relative residual of 1e-9;
* k_e / k_f from the heat flux and the gradient of the plane-averaged temperature over the central
  part of the slab (away from the isothermal planes, which cut through particles).

For a uniform medium (kappa = 1) the scheme is exact to round-off, whatever the grid; a simple-cubic
lattice (`--lattice`) checks it against `benches/cell_fd.py`'s graded, extrapolated unit cell.

Usage (benches/bed_fd.sh runs the whole comparison):
  python3 benches/bed_fd.py PACKING --box 0.006 --point-contacts OUT
  python3 benches/bed_fd.py PACKING --box 0.006 --slab 0.004 0.011 [--n 16,24,32] [--s 2] [--kappa 1,10,38,100]
  python3 benches/bed_fd.py --lattice [--n ...]
(needs numpy, scipy, pyamg)
"""
import argparse
import time

import numpy as np
import scipy.sparse as sp
import pyamg


def solid_lengths(centres, radii, axis, box, zlim, n_cells, h, s):
    """Solid length along every sample line of `axis` in every interval between cell centres.

    Returns LS of shape (Nu*s, Nv*s, n_int) and the interval lengths."""
    ax = {"x": 0, "y": 1, "z": 2}[axis]
    Nx, Ny, Nz = n_cells
    z0, z1 = zlim
    if ax == 2:
        tu, tv = 0, 1
        Nu, Nv = Nx, Ny
        Lu, Lv = box, box
        cz = z0 + (np.arange(Nz) + 0.5) * h
        P = np.concatenate(([z0], cz, [z1]))
        per_a = None
        offu, offv = 0.0, 0.0
    else:
        tu, tv = (1, 2) if ax == 0 else (0, 2)
        Nu, Nv = (Ny, Nz) if ax == 0 else (Nx, Nz)
        Lu, Lv = box, None
        Na = Nx if ax == 0 else Ny
        P = (np.arange(Na + 1) + 0.5) * h          # intervals [c_i, c_{i+1}], the last wraps
        per_a = box
        offu, offv = 0.0, z0
    n_int = len(P) - 1
    LS = np.zeros((Nu * s, Nv * s, n_int))
    du = h / s
    su = (np.arange(Nu * s) + 0.5) * du + offu      # sample-line coordinates
    sv = (np.arange(Nv * s) + 0.5) * du + offv
    for c, R in zip(centres, radii):
        # images across the periodic transverse direction(s) and along a periodic axis
        imgs_u = [c[tu] + k * box for k in (-1, 0, 1)]
        imgs_v = [c[tv] + k * box for k in (-1, 0, 1)] if Lv is not None else [c[tv]]
        imgs_a = [c[ax] + k * box for k in (-1, 0, 1)] if per_a is not None else [c[ax]]
        for cu in imgs_u:
            iu0 = max(int(np.floor((cu - R - offu) / du)), 0)
            iu1 = min(int(np.ceil((cu + R - offu) / du)), Nu * s)
            if iu0 >= iu1:
                continue
            for cv in imgs_v:
                iv0 = max(int(np.floor((cv - R - offv) / du)), 0)
                iv1 = min(int(np.ceil((cv + R - offv) / du)), Nv * s)
                if iv0 >= iv1:
                    continue
                U = su[iu0:iu1][:, None]
                V = sv[iv0:iv1][None, :]
                rho2 = (U - cu) ** 2 + (V - cv) ** 2
                w = np.sqrt(np.maximum(R * R - rho2, 0.0))  # half chord, 0 off the sphere
                for ca in imgs_a:
                    k0 = max(np.searchsorted(P, ca - R) - 1, 0)
                    k1 = min(np.searchsorted(P, ca + R) + 1, len(P))
                    if k1 - k0 < 2:
                        continue
                    p = P[k0:k1][None, None, :]
                    F = np.clip(p - (ca - w)[:, :, None], 0.0, 2.0 * w[:, :, None])
                    LS[iu0:iu1, iv0:iv1, k0:k1 - 1] += np.diff(F, axis=2)
    return LS, np.diff(P)


def conductances(LS, Lint, kappa, s, h):
    L = Lint[None, None, :]
    ls = np.minimum(LS, L)
    g = (h / s) ** 2 / (ls / kappa + (L - ls))
    Nu, Nv = LS.shape[0] // s, LS.shape[1] // s
    return g.reshape(Nu, s, Nv, s, -1).sum(axis=(1, 3))


def solve(geom, kappa, n_cells, h, s, central, zlim):
    Nx, Ny, Nz = n_cells
    Gz = conductances(*geom["z"], kappa, s, h)                      # (Nx, Ny, Nz+1)
    Gx = conductances(*geom["x"], kappa, s, h)                      # (Ny, Nz, Nx): [j,k,i] i->i+1
    Gy = conductances(*geom["y"], kappa, s, h)                      # (Nx, Nz, Ny): [i,k,j] j->j+1
    Gx = np.transpose(Gx, (2, 0, 1))                                # [i, j, k]
    Gy = np.transpose(Gy, (0, 2, 1))                                # [i, j, k]
    idx = np.arange(Nx * Ny * Nz).reshape(Nx, Ny, Nz)
    rows, cols, vals = [], [], []
    diag = np.zeros((Nx, Ny, Nz))

    def link(a, b, g):
        rows.append(a.ravel()); cols.append(b.ravel()); vals.append(-g.ravel())
        rows.append(b.ravel()); cols.append(a.ravel()); vals.append(-g.ravel())

    link(idx, np.roll(idx, -1, axis=0), Gx); diag += Gx + np.roll(Gx, 1, axis=0)
    link(idx, np.roll(idx, -1, axis=1), Gy); diag += Gy + np.roll(Gy, 1, axis=1)
    gz_in = Gz[:, :, 1:Nz]
    link(idx[:, :, :-1], idx[:, :, 1:], gz_in)
    diag[:, :, :-1] += gz_in; diag[:, :, 1:] += gz_in
    diag[:, :, 0] += Gz[:, :, 0]; diag[:, :, -1] += Gz[:, :, Nz]
    rows.append(idx.ravel()); cols.append(idx.ravel()); vals.append(diag.ravel())
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(idx.size, idx.size))
    b = np.zeros((Nx, Ny, Nz)); b[:, :, 0] = Gz[:, :, 0]               # T = 1 below, 0 above
    ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric")
    res = []
    T = ml.solve(b.ravel(), tol=1e-9, accel="cg", maxiter=400, residuals=res)
    T = T.reshape(Nx, Ny, Nz)
    box = Nx * h
    Q_in = (Gz[:, :, 0] * (1.0 - T[:, :, 0])).sum()
    Q_out = (Gz[:, :, Nz] * T[:, :, -1]).sum()
    q = 0.5 * (Q_in + Q_out) / box ** 2
    zc = zlim[0] + (np.arange(Nz) + 0.5) * h
    Tm = T.mean(axis=(0, 1))
    sel = (zc >= central[0]) & (zc <= central[1])
    slope = np.polyfit(zc[sel], Tm[sel], 1)[0]
    k_grad = q / -slope
    k_plate = q * (zlim[1] - zlim[0])
    return k_grad, k_plate, abs(Q_in - Q_out) / Q_in, len(res)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("packing", nargs="?")
    ap.add_argument("--box", type=float, help="periodic width in x and y [m]")
    ap.add_argument("--slab", type=float, nargs=2, help="z_lo z_hi of the isothermal planes [m]")
    ap.add_argument("--central", type=float, default=0.6, help="fraction of the slab (centred) for the gradient")
    ap.add_argument("--lattice", action="store_true", help="simple-cubic touching spheres, 2 x 2 cells wide, 5 deep")
    ap.add_argument("--n", default="16,24,32", help="cells per mean diameter")
    ap.add_argument("--s", type=int, default=2, help="sample lines per cell edge")
    ap.add_argument("--kappa", default="1,10,38,100")
    ap.add_argument("--csv", help="also write the rows (n, kappa, k_grad, k_plates) to this file")
    ap.add_argument("--point-contacts", metavar="OUT",
                    help="write the packing with every radius reduced by the same amount, so that the "
                         "closest pair is 2e-4 R apart (no overlaps: point contacts), and stop")
    a = ap.parse_args()
    if a.point_contacts:
        data = np.loadtxt(a.packing, comments="#")
        p, r = data[:, 1:4], data[:, 4]
        dx = p[:, None, :] - p[None, :, :]
        dx[..., :2] -= a.box * np.round(dx[..., :2] / a.box)
        dist = np.sqrt((dx ** 2).sum(-1))
        np.fill_diagonal(dist, np.inf)
        overlap = (r[:, None] + r[None, :] - dist).max()
        shrink = max(overlap, 0.0) / 2 + 1e-4 * r.mean()
        data[:, 4] = r - shrink
        np.savetxt(a.point_contacts, data, fmt=["%d"] + ["%.16e"] * 4, header="thermobed packing: id x y z radius [m]")
        print(f"largest overlap {overlap / r.mean():.3e} R; every radius reduced by {shrink / r.mean():.3e} R")
        return
    if a.lattice:
        d = 1.0
        g = np.arange(2) + 0.5
        pts = np.array([(x, y, z) for x in g for y in g for z in np.arange(7) + 0.5])
        centres, radii = pts, np.full(len(pts), 0.5)
        box, zlim = 2.0, (1.0, 6.0)
    else:
        data = np.loadtxt(a.packing, comments="#")
        centres, radii = data[:, 1:4], data[:, 4]
        box, zlim = a.box, tuple(a.slab)
        d = 2.0 * radii.mean()
    keep = (centres[:, 2] + radii > zlim[0]) & (centres[:, 2] - radii < zlim[1])
    centres, radii = centres[keep], radii[keep]
    Lz = zlim[1] - zlim[0]
    c0 = zlim[0] + 0.5 * (1 - a.central) * Lz
    central = (c0, c0 + a.central * Lz)
    kappas = [float(k) for k in a.kappa.split(",")]
    print(f"{len(centres)} spheres in the slab; box {box / d:.3f} d, slab {Lz / d:.3f} d; s = {a.s}")
    rows = []
    print("n_per_d  cells       kappa   k_e/k_f (gradient)  k_e/k_f (plates)  |Q_in-Q_out|/Q  iterations  seconds")
    for n in [int(x) for x in a.n.split(",")]:
        h = d / n
        Nx = int(round(box / h)); h = box / Nx
        Nz = int(round(Lz / h))
        zl = (zlim[0], zlim[0] + Nz * h)
        t0 = time.time()
        geom = {ax: solid_lengths(centres, radii, ax, box, zl, (Nx, Nx, Nz), h, a.s) for ax in "xyz"}
        tg = time.time() - t0
        for kappa in kappas:
            t0 = time.time()
            kg, kp, bal, it = solve(geom, kappa, (Nx, Nx, Nz), h, a.s, central, zl)
            print(f"{n:7d}  {Nx}x{Nx}x{Nz}  {kappa:7g}  {kg:18.4f}  {kp:16.4f}  {bal:14.1e}  {it:10d}  {time.time() - t0 + tg:7.1f}",
                  flush=True)
            tg = 0.0
            rows.append((n, kappa, kg, kp))
            if a.csv:
                with open(a.csv, "w") as f:
                    f.write("n_per_d,kappa,k_e_gradient,k_e_plates\n")
                    f.writelines(f"{r[0]},{r[1]},{r[2]:.6f},{r[3]:.6f}\n" for r in rows)


if __name__ == "__main__":
    main()
