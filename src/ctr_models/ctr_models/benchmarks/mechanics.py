"""Benchmarks of the mechanics model and the fast model (``ctr-models bench --suite mechanics``).

Configuration space (that of seed 002's robot; the default tube set is its Table I): tubes
1..n-1 sit with their first (transmission) section behind the entry point,
beta_i = -length(first section); alpha_1 = 0; alpha_2..alpha_n in [-pi, pi); the innermost
tube is extended by L in [0, length(last section)] beyond its retracted position,
beta_n = L - length(first section) - length(last section). For three tubes the batch is the
40 x 40 x 40 grid of seed 002 over (alpha_2, alpha_3, L_3).

Figures: cold solve (each from zero), warm-started solve along a teleoperation-like path
(1 kHz with 1 rad/s and 10 mm/s joint speeds), solve under a tip force, fast-model evaluation
fed the mechanics base torques (with its tip error against the mechanics model), and the
wall time of the whole batch through ``solve_batch`` (numba threads over the cores).
"""
from __future__ import annotations

import os
import time

import numba
import numpy as np

from ctr_models.benchmarks import suite_tubeset
from ctr_models.fast_model import FastModel
from ctr_models.mechanics import MechanicsModel
from ctr_models.timing import machine_description, summarize


class ConfigurationSpace:
    """Seed-002-shaped joint space of a tube set (see the module docstring)."""

    def __init__(self, tubeset):
        tubes = tubeset.tubes
        self.n = len(tubes)
        self.base_beta = np.array([-tube.sections[0].length for tube in tubes])
        last = tubes[-1]
        self.extension = last.sections[-1].length if len(last.sections) > 1 else 0.0
        self.base_beta[-1] = -last.sections[0].length - self.extension

    def configurations(self, rotations: np.ndarray, extensions: np.ndarray):
        """(betas, alphas) for rotations (M, n-1) of tubes 2..n and extensions (M,) in [0, 1]."""
        count = rotations.shape[0]
        betas = np.tile(self.base_beta, (count, 1))
        betas[:, -1] += extensions * self.extension
        alphas = np.zeros((count, self.n))
        alphas[:, 1:] = rotations
        return betas, alphas

    def random(self, count: int, rng):
        """Uniformly random configurations."""
        rotations = rng.uniform(-np.pi, np.pi, (count, self.n - 1))
        return self.configurations(rotations, rng.uniform(0.0, 1.0, count))

    def grid(self, points: int):
        """points^3 grid over (alpha_2, alpha_3, L_3) for three tubes; random otherwise."""
        if self.n != 3:
            return self.random(points ** 3, np.random.default_rng(2))
        angles = np.linspace(-np.pi, np.pi, points, endpoint=False)
        a2, a3, ext = np.meshgrid(angles, angles, np.linspace(0.0, 1.0, points), indexing='ij')
        return self.configurations(np.column_stack([a2.ravel(), a3.ravel()]), ext.ravel())


def _load_average() -> str:
    try:
        return ' '.join(f'{value:.2f}' for value in os.getloadavg())
    except OSError:
        return 'n/a'


def _timed(func, items) -> tuple[object, list[float]]:
    samples = []
    results = []
    clock = time.perf_counter
    for item in items:
        t0 = clock()
        results.append(func(*item))
        samples.append(clock() - t0)
    return results, samples


def run(args) -> int:
    """Print the mechanics and fast-model figures; return 0, or 2 on a bad tube-set file."""
    tubeset = suite_tubeset(args)
    if tubeset is None:
        return 2
    quick = bool(getattr(args, 'quick', False))
    repeats = args.repeats or (50 if quick else 300)
    grid_points = 10 if quick else 40
    print(f'machine: {machine_description()}; numba {numba.__version__}, '
          f'{numba.get_num_threads()} threads; load average {_load_average()}')
    print(f'tube set: {tubeset.name} ({tubeset.n_tubes} tubes), file {args.tubes}')
    model = MechanicsModel(tubeset)
    fast = FastModel(tubeset)
    space = ConfigurationSpace(tubeset)
    rng = np.random.default_rng(1)

    t0 = time.perf_counter()                       # compile or load the numba cache
    betas, alphas = space.random(4, rng)
    first = model.solve(betas[0], alphas[0])
    model.solve(betas[0], alphas[0], tip_force=[0.05, 0.0, 0.0])
    fast.evaluate(betas[0], alphas[0], first.base_torques)
    model.solve_batch(betas, alphas)
    print(f'numba compile / cache load: {time.perf_counter() - t0:.2f} s (not in the figures)')
    print(f'mechanics step {model.step * 1e3:g} mm, tol {model.tol:g} 1/m; fast model segment '
          f'{fast.segment_length * 1e3:g} mm')

    betas, alphas = space.random(repeats, rng)
    cold, samples = _timed(model.solve, zip(betas, alphas, strict=True))
    print(summarize(samples).format('mechanics solve, cold start'))
    failures = sum(not r.success for r in cold)
    print(f'  cold: {failures} of {repeats} did not converge; median '
          f'{np.median([r.nit for r in cold]):.0f} Newton iterations')

    _warm_path(model, space, repeats * 4)
    _loaded(model, betas[:max(repeats // 2, 1)], alphas[:max(repeats // 2, 1)])
    _fast(fast, cold, betas, alphas)
    _batch(model, space, grid_points)
    print(f'load average at the end: {_load_average()}')
    return 0


def _warm_path(model, space, steps: int) -> None:
    """Teleoperation-like path: 1 kHz, rotations at 1 rad/s, extension at 10 mm/s."""
    dt = 1e-3
    t = np.arange(steps) * dt
    rotations = np.column_stack([0.3 + np.sin(1.0 * t + k) for k in range(space.n - 1)])
    stroke = max(space.extension, 1e-9)
    ext = 0.5 + 0.4 * np.sin(t * 0.010 / (0.4 * stroke))      # peak speed 10 mm/s
    betas, alphas = space.configurations(rotations, ext)
    previous = model.solve(betas[0], alphas[0])
    samples = []
    iterations = []
    failures = 0
    clock = time.perf_counter
    for k in range(1, steps):
        t0 = clock()
        result = model.solve(betas[k], alphas[k], warm_start=previous)
        samples.append(clock() - t0)
        iterations.append(result.nfev)
        failures += not result.success
        previous = result if result.success else previous
    print(summarize(samples).format('mechanics solve, warm start (1 kHz path)'))
    print(f'  warm: {failures} of {steps - 1} did not converge; median '
          f'{np.median(iterations):.0f} residual evaluations per solve')


def _loaded(model, betas, alphas) -> None:
    force = np.array([0.05, -0.03, 0.02])
    results, samples = _timed(lambda b, a: model.solve(b, a, tip_force=force),
                              zip(betas, alphas, strict=True))
    print(summarize(samples).format('mechanics solve, tip force, cold'))
    print(f'  loaded: {sum(not r.success for r in results)} of {len(results)} did not converge')


def _fast(fast, cold, betas, alphas) -> None:
    items = [(b, a, r.base_torques) for b, a, r in zip(betas, alphas, cold, strict=True)
             if r.success]
    results, samples = _timed(fast.evaluate, items)
    print(summarize(samples).format('fast model evaluate (mechanics torques)', 'us'))
    errors = [np.linalg.norm(f.tip_position - r.tip_position) for f, r in
              zip(results, [r for r in cold if r.success], strict=True) if f.success]
    singular = sum(f.singular for f in results)
    if errors:
        print(f'  fast vs mechanics tip: median {1e3 * np.median(errors):.3f} mm, max '
              f'{1e3 * np.max(errors):.3f} mm over {len(errors)}; {singular} singular '
              f'(theta_2 near 90 deg)')


def _batch(model, space, points: int) -> None:
    betas, alphas = space.grid(points)     # L_3 varies fastest: neighbours are close
    count = betas.shape[0]
    results = {}
    for label, chain in (('cold', 0), (f'warm sweep {points}', points)):
        t0 = time.perf_counter()
        batch = model.solve_batch(betas, alphas, warm_chain=chain)
        wall = time.perf_counter() - t0
        results[label] = batch
        print(f'{f"solve_batch {count} solves, {label}":<44s} wall {wall:8.2f} s  '
              f'({1e3 * wall / count:.3f} ms per solve, {numba.get_num_threads()} threads)')
        print(f'  {label}: {int((~batch.success).sum())} of {count} did not converge; median '
              f'{np.median(batch.nit):.0f} Newton iterations')
    cold, warm = results.values()
    both = cold.success & warm.success
    gap = np.linalg.norm(cold.tip_positions[both] - warm.tip_positions[both], axis=1)
    print(f'  cold vs sweep tip: {int((gap > 1e-6).sum())} of {int(both.sum())} differ by more '
          f'than 1 um (other equilibrium branch), max {1e3 * gap.max():.2f} mm')
