#!/usr/bin/env python3
"""A settle server for preload's settle protocol (docs/settle-protocol.md), in Python + numpy.

Its own rod model, independent of preload's code: a chain of stretch springs and curvature
springs, clamped at the root, solved for static equilibrium by Newton's method.

Model (SI inside; positions arrive in groom units and are divided by units_per_meter):
- stretch: 1/2 EA (|e| - L)^2 / L per edge (L its rest length);
- bending: 1/2 EI / l |(t_i - t_{i-1}) - (T_i - T_{i-1})|^2 per vertex, t the unit edge tangents,
  T the rest ones, l the vertex's rest Voronoi length; at the root, t_{-1} = T_{-1} = the clamp
  tangent, so the clamp holds the first edge's direction (a rest shape may bend there). The
  curvature is compared in world axes: exact for straight rest shapes, a simplification for
  curved ones that turn far under load (fine for a closed box the optimizer treats as given);
- gravity: lumped masses rho A (half of each adjacent edge), force factor * m_i * gravity.
Newton: exact gradient, Hessian by central differences of the gradient (vectorised), a
Levenberg shift where it is not positive definite, backtracking on the energy. Converged means
max |force| over the strand's weight below TOLERANCE and the Hessian positive definite (else the
state is pushed along the lowest mode and Newton goes on; 'unstable' if that does not help).

Run it through preload:  preload run IN -o OUT --settle-cmd "python3 examples/python-settle/server.py"
"""

import json
import sys

import numpy as np

YOUNG = 3.5e9  # Pa
DENSITY = 1300.0  # kg/m^3
RADIUS = 5e-5  # m, when the request has no radii
TOLERANCE = 1e-9  # force residual over strand weight
MAX_ITERATIONS = 200


def tangents(x):
    """Unit edge tangents and lengths of points x (..., n, 3)."""
    e = x[..., 1:, :] - x[..., :-1, :]
    length = np.sqrt(np.sum(e * e, axis=-1))
    return e / length[..., None], length


class Strand:
    def __init__(self, problem):
        upm = float(problem["units_per_meter"])
        self.upm = upm
        rest = np.array(problem["rest"], dtype=float) / upm
        self.n = len(rest)
        self.root = np.array(problem["clamp"]["root"], dtype=float) / upm
        self.clamp = np.array(problem["clamp"]["tangent"], dtype=float)
        radii = problem.get("radii")
        r = np.full(self.n, RADIUS) if radii is None else np.array(radii, dtype=float) / upm
        edge_r = 0.5 * (r[1:] + r[:-1])
        area = np.pi * edge_r**2
        self.ea = YOUNG * area
        t_rest, self.rest_length = tangents(rest)
        # Curvature springs at vertices 0..n-2 (vertex i joins edge i-1 and edge i; edge -1 is
        # the clamp).
        prev = np.vstack([self.clamp, t_rest[:-1]])
        self.rest_turn = t_rest - prev
        voronoi = np.concatenate([[0.5 * self.rest_length[0]],
                                  0.5 * (self.rest_length[1:] + self.rest_length[:-1])])
        self.ei_over_l = YOUNG * np.pi * edge_r**4 / 4.0 / voronoi
        mass_edge = DENSITY * area * self.rest_length
        self.mass = np.zeros(self.n)
        self.mass[1:] += 0.5 * mass_edge
        self.mass[:-1] += 0.5 * mass_edge
        load = problem["load"]
        self.accel = np.array(load["gravity"], dtype=float) * float(load["factor"])
        self.force = self.mass[:, None] * self.accel[None, :]
        self.weight = float(np.sum(self.mass[1:])) * float(np.sqrt(self.accel @ self.accel))
        self.held = {0: self.root}
        for pin in problem["pins"]:
            self.held[int(pin["vertex"])] = np.array(pin["position"], dtype=float) / upm
        self.free = [j for j in range(self.n) if j not in self.held]

    def energy(self, x):
        t, length = tangents(x)
        stretch = 0.5 * np.sum(self.ea * (length - self.rest_length) ** 2 / self.rest_length, axis=-1)
        prev = np.concatenate([np.broadcast_to(self.clamp, t[..., :1, :].shape), t[..., :-1, :]], axis=-2)
        d = t - prev - self.rest_turn
        bend = 0.5 * np.sum(self.ei_over_l * np.sum(d * d, axis=-1), axis=-1)
        work = np.sum(self.force * x, axis=(-2, -1))
        return stretch + bend - work

    def gradient(self, x):
        """dE/dx for x of shape (..., n, 3)."""
        t, length = tangents(x)
        g = np.zeros_like(x)
        # Stretch: dE/de = EA (|e| - L)/L t.
        ge = (self.ea * (length - self.rest_length) / self.rest_length)[..., None] * t
        # Bending: d = t_i - t_{i-1} - rest_turn_i; dE/dt_i += k_i d_i, dE/dt_{i-1} -= k_i d_i.
        prev = np.concatenate([np.broadcast_to(self.clamp, t[..., :1, :].shape), t[..., :-1, :]], axis=-2)
        d = (t - prev - self.rest_turn) * self.ei_over_l[:, None]
        gt = d.copy()
        gt[..., :-1, :] -= d[..., 1:, :]
        # dt/de = (I - t t^T)/|e|.
        ge += (gt - np.sum(gt * t, axis=-1)[..., None] * t) / length[..., None]
        g[..., 1:, :] += ge
        g[..., :-1, :] -= ge
        return g - self.force

    def place_held(self, x):
        for j, p in self.held.items():
            x[j] = p
        return x

    def solve(self, start):
        x = self.place_held(start.copy())
        free = self.free
        dof = 3 * len(free)
        scale = self.weight if self.weight > 0 else 1.0
        iterations = 0
        escapes = 0
        if dof == 0:
            return x, "converged", iterations, 0.0
        h = 1e-7 * max(float(np.max(self.rest_length)), 1e-12)
        # The residual's rounding floor: stretch forces EA (|e| - L)/L are differences of
        # lengths known to about 1e-16 |e|, so below about 64 eps EA / weight the residual is
        # noise (a stretch-stiff, bend-soft hair reaches it before 1e-9).
        floor = 64.0 * np.finfo(float).eps * float(np.max(self.ea)) / scale
        tolerance = max(TOLERANCE, floor)
        status = "iteration_cap"
        residual = np.inf
        for iterations in range(1, MAX_ITERATIONS + 1):
            g = self.gradient(x)[free].reshape(-1)
            residual = float(np.max(np.abs(g))) / scale
            hess = self.hessian(x, h)
            lowest = np.linalg.eigvalsh(hess)[0]
            norm = max(float(np.max(np.abs(hess))), 1e-300)
            if not np.all(np.isfinite(g)) or not np.isfinite(lowest):
                return x, "non_finite", iterations, residual
            if residual < tolerance:
                if lowest > -1e-9 * norm:
                    return x, "converged", iterations, residual
                if escapes >= 5:
                    return x, "unstable", iterations, residual
                escapes += 1
                w, v = np.linalg.eigh(hess)
                step = v[:, 0] * 0.01 * float(np.sum(self.rest_length))
                x = self.try_step(x, step, force=True)
                continue
            shift = 0.0 if lowest > 1e-12 * norm else (1e-12 * norm - lowest) * 2.0
            step = -np.linalg.solve(hess + shift * np.eye(dof), g)
            new = self.try_step(x, step)
            if new is None:
                return x, "line_search_stalled", iterations, residual
            # Before the next iteration re-measures it.
            x = new
        return x, status, iterations, residual

    def hessian(self, x, h):
        free = self.free
        dof = 3 * len(free)
        probes = np.broadcast_to(x, (2 * dof,) + x.shape).copy()
        for k in range(dof):
            j, c = free[k // 3], k % 3
            probes[2 * k, j, c] += h
            probes[2 * k + 1, j, c] -= h
        g = self.gradient(probes)[:, free, :].reshape(2 * dof, dof)
        hess = (g[0::2] - g[1::2]) / (2.0 * h)
        return 0.5 * (hess + hess.T)

    def curve(self, x, step, alpha):
        """The trial point along the step, re-chained: each edge into a free vertex takes the
        stepped direction and its length to first order (the step's component along the edge).
        A bend-soft, stretch-stiff chain turns its edges under load; a straight-line step would
        stretch a turning edge to second order and be cut short by the line search."""
        dx = np.zeros_like(x)
        dx[self.free] = alpha * step.reshape(-1, 3)
        linear = x + dx
        out = linear.copy()
        for j in range(1, self.n):
            if j in self.held:
                continue
            d = linear[j] - linear[j - 1]
            length = np.sqrt(d @ d)
            old = x[j] - x[j - 1]
            old_length = np.sqrt(old @ old)
            new_length = old_length + (dx[j] - dx[j - 1]) @ old / old_length
            if length > 0 and new_length > 0:
                out[j] = out[j - 1] + d * (new_length / length)
        return out

    def force_residual(self, x):
        return float(np.max(np.abs(self.gradient(x)[self.free])))

    def try_step(self, x, step, force=False):
        """Backtracking along the re-chained curve: the first trial that lowers the energy, or,
        where the energy's change is below its rounding, lowers the force residual."""
        e0 = self.energy(x)
        r0 = self.force_residual(x)
        noise = 1e-13 * (abs(e0) + float(np.sum(np.abs(self.force * x))))
        alpha = 1.0
        for _ in range(40):
            trial = self.curve(x, step, alpha)
            e = self.energy(trial)
            if force or (np.isfinite(e) and (e < e0 or (e - e0 <= noise and self.force_residual(trial) < r0))):
                return trial
            alpha *= 0.5
        return None


def settle(problem):
    strand = Strand(problem)
    warm = problem.get("warm")
    if warm is None:
        start = np.array(problem["rest"], dtype=float) / strand.upm
    else:
        start = np.array(warm["positions"], dtype=float) / strand.upm
    x, status, iterations, residual = strand.solve(start)
    positions = (x * strand.upm).tolist()
    return {
        "id": problem["id"],
        "positions": positions,
        "status": status,
        "report": {"solver_iterations": iterations, "residual": residual if np.isfinite(residual) else None},
    }


def main():
    for line in sys.stdin:
        message = json.loads(line)
        op = message.get("op")
        if op == "hello":
            if message.get("protocol") != 1:
                reply = {"error": "this server speaks protocol 1"}
            else:
                reply = {"protocol": 1, "name": "python-numpy/chain", "batch": True}
        elif op == "settle":
            reply = {"batch": message["batch"], "strands": [settle(p) for p in message["strands"]]}
        elif op == "bye":
            return
        else:
            reply = {"error": f"unknown op {op!r}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
