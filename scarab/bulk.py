"""Bulk measures of a packing, computed identically from any code's RunResult, and the
statistical verdict of a peer's measures against an ensemble of native runs.

Where ball-by-ball comparison means nothing (a poured frictional packing: stick-slip
decisions amplify round-off until two codes' packings differ grain for grain), codes are
compared by what a packing is made of. Every measure is of the final state (SI units):

- `packing_fraction`: solid volume fraction in the case's axis-aligned measurement region,
  by a fixed quasi-random quadrature: the same QUADRATURE_POINTS scrambled Sobol points
  (seed SOBOL_SEED) for every code, each tested against the spheres (cKDTree). Its error,
  measured against exact fractions: one sphere (radius 0.1-0.45 of a cube, anywhere inside
  it, 200 draws) 3.5e-4 RMS, 1.2e-3 at most; a simple cubic lattice (pi/6) over 4 x 4 x 4
  of its cells, shifted at random (50 draws), 6.3e-4 RMS, 1.4e-3 at most: a tenth of the
  spread of a 120-ball poured packing's fraction (README, "Statistics mode");
- `coordination`: the mean number of contacts carrying force (fn > 0, walls included) per
  ball, over the balls that are not rattlers; a rattler has fewer than 2 such contacts and
  is counted apart (`rattler_fraction`, of all balls); its distribution
  `contacts_per_ball`, every ball's count (rattlers included);
- `force_distribution`: P(f/<f>), the ball-ball normal forces fn > 0 over their mean
  (samples `force_over_mean`);
- `fabric`: the fabric tensor F = <n n> of the unit normals of the ball-ball contacts with
  fn > 0, and its anisotropy a = sqrt(3/2 D:D) of its deviator D = F - I/3 (0: isotropic,
  1: every normal along one axis) (`fabric_anisotropy`);
- `wall_force`: each wall's normal force (N), the sum of fn of its contacts
  (`wall_force_<wall>`), from the final contact forces every code writes;
- `kinetic_energy`: translational and, where balls turn, rotational (J); `speed`: the mean
  and standard deviation of the balls' speeds (m/s), where the result has velocities.

A peer passes a scalar when |x - mean| <= z std of the ensemble's values (the sample
standard deviation, ddof = 1); a distribution when the two-sample Kolmogorov-Smirnov test of
its samples against the ensemble's pooled samples gives p >= the significance (see
`judge`). A small ensemble's std is itself uncertain, so a peer of the same physics fails a
scalar more often than a normal z suggests: `false_alarm_rate` (Student's t).
"""

import functools
import math
from dataclasses import dataclass, field

import numpy as np

QUADRATURE_POINTS = 2**15  # Sobol points of the packing fraction's quadrature
SOBOL_SEED = 20261224      # its scrambling: every code is measured with the same points
RATTLER_CONTACTS = 2       # a ball with fewer contacts carrying force is a rattler


@dataclass
class BulkMeasures:
    """The bulk measures of one run: scalars (name -> float, SI) and distributions (name ->
    samples, 1-D array)."""

    scalars: dict = field(default_factory=dict)
    distributions: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=4)
def _unit_points(points):
    """`points` scrambled Sobol points in the unit cube ((points, 3)), the same every call."""
    from scipy.stats import qmc

    unit = qmc.Sobol(3, scramble=True, seed=SOBOL_SEED).random(points)
    unit.setflags(write=False)
    return unit


def packing_fraction(centres, radii, region, points=QUADRATURE_POINTS):
    """Solid fraction of the box `region` ((2, 3): low and high corners, m) covered by the
    spheres at `centres` ((n, 3), m) of `radii` (m): the share of the fixed Sobol points in
    it that lie inside a sphere (spheres may overlap the region's faces or each other; an
    overlap is counted once)."""
    from scipy.spatial import cKDTree

    low, high = np.asarray(region, dtype=float)
    x = low + _unit_points(points) * (high - low)
    pairs = cKDTree(x).sparse_distance_matrix(cKDTree(centres), float(radii.max()), output_type="ndarray")
    covered = np.zeros(points, dtype=bool)
    covered[pairs["i"][pairs["v"] < radii[pairs["j"]]]] = True
    return float(covered.mean())


def contacts_per_ball(case, result):
    """Each ball's number of contacts carrying force (fn > 0, wall contacts included), in
    the order of result.ids."""
    c = result.contacts
    loaded = c.fn > 0.0
    wall = np.isin(c.b, case.wall_names())
    index = np.searchsorted(result.ids, c.a[loaded])
    partners = np.searchsorted(result.ids, c.b[loaded & ~wall].astype(np.int64))
    return np.bincount(np.concatenate([index, partners]), minlength=len(result.ids))


def fabric_anisotropy(normals):
    """sqrt(3/2 D:D), D the deviator of the fabric tensor <n n> of unit `normals` ((m, 3));
    nan without normals."""
    if not len(normals):
        return math.nan
    deviator = normals.T @ normals / len(normals) - np.eye(3) / 3.0
    return float(np.sqrt(1.5 * np.sum(deviator * deviator)))


def measure(case, result, statistics):
    """The BulkMeasures `statistics` (the case's Statistics) chooses, of `result` (any code's
    RunResult of `case`)."""
    chosen, out = statistics.measures, BulkMeasures()
    c = result.contacts
    index = case.index_of(result.ids)
    ball_pair = ~np.isin(c.b, case.wall_names()) & (c.fn > 0.0)
    if "packing_fraction" in chosen:
        out.scalars["packing_fraction"] = packing_fraction(result.positions, case.radii[index], statistics.region)
    if "coordination" in chosen:
        counts = contacts_per_ball(case, result)
        held = counts >= RATTLER_CONTACTS
        out.scalars["coordination"] = float(counts[held].mean()) if held.any() else math.nan
        out.scalars["rattler_fraction"] = float(1.0 - held.mean())
        out.distributions["contacts_per_ball"] = counts.astype(float)
    if "force_distribution" in chosen:
        forces = c.fn[ball_pair]
        out.distributions["force_over_mean"] = forces / forces.mean() if len(forces) else forces
    if "fabric" in chosen:
        out.scalars["fabric_anisotropy"] = fabric_anisotropy(c.normal[ball_pair])
    if "wall_force" in chosen:
        for name in case.wall_names():
            out.scalars[f"wall_force_{name}"] = float(c.fn[c.b == name].sum())
    if "kinetic_energy" in chosen and result.velocities is not None:
        energy = 0.5 * np.sum(case.masses[index] * np.sum(result.velocities ** 2, axis=1))
        if result.spins is not None:
            energy += 0.5 * np.sum(case.inertias[index] * np.sum(result.spins ** 2, axis=1))
        out.scalars["kinetic_energy"] = float(energy)
    if "speed" in chosen and result.velocities is not None:
        speeds = np.linalg.norm(result.velocities, axis=1)
        out.scalars["mean_speed"] = float(speeds.mean())
        out.scalars["speed_spread"] = float(speeds.std())
    return out


UNITS = {"packing_fraction": "-", "coordination": "-", "rattler_fraction": "-", "fabric_anisotropy": "-",
         "kinetic_energy": "J", "mean_speed": "m/s", "speed_spread": "m/s", "wall_force": "N"}


def unit_of(name):
    """The unit of a scalar measure's name."""
    return UNITS.get(name, UNITS["wall_force"] if name.startswith("wall_force_") else "-")


def false_alarm_rate(members, z):
    """The probability that a value drawn from the ensemble's own (normal) distribution lies
    beyond mean +- z std of `members` values: (x - mean) / (std sqrt(1 + 1/N)) follows
    Student's t with N - 1 degrees of freedom (a prediction interval). 3 std of 6 members:
    0.039; 4 std: 0.014; 4 std of 8 members: 0.0070; 3 std of 20: 0.0086."""
    from scipy.stats import t

    return float(2.0 * t.sf(z / math.sqrt(1.0 + 1.0 / members), members - 1))


@dataclass(frozen=True)
class Judgement:
    """One measure of one peer against the ensemble. Scalars: value, the ensemble's mean and
    std, statistic = |value - mean| / std (z) and its limit z. Distributions: statistic = the
    Kolmogorov-Smirnov distance D of the peer's samples and the pooled ensemble's, limit the
    D at which p falls to the significance, p_value, the sample counts."""

    code: str
    name: str
    kind: str               # "scalar" or "distribution"
    statistic: float
    limit: float
    passed: bool
    value: float = math.nan
    mean: float = math.nan
    std: float = math.nan
    p_value: float = math.nan
    significance: float = math.nan
    samples: int = 0        # the peer's samples (distributions), the ensemble's members (scalars)
    pooled: int = 0

    def describe(self):
        """One line: what was measured and how it was judged."""
        if self.kind == "scalar":
            return (f"{self.value:.6g} {unit_of(self.name)} against the ensemble's {self.mean:.6g} +- {self.std:.3g} "
                    f"(z = {self.statistic:.3g}, limit {self.limit:g}; a run of the same physics lies beyond it "
                    f"with probability {false_alarm_rate(self.samples, self.limit):.2g})")
        return (f"KS D = {self.statistic:.4g} of {self.samples} samples against {self.pooled} pooled (p = "
                f"{self.p_value:.3g}, significance {self.significance:g}; D at the significance {self.limit:.4g})")


def scalar_judgement(code, name, value, ensemble, z):
    """`value` against the ensemble's values of the measure (z-score of limit `z`). With no
    spread, only the ensemble's own value passes; a value the peer did not measure fails."""
    values = np.asarray(ensemble, dtype=float)
    mean, std = float(values.mean()), float(values.std(ddof=1))
    if not math.isfinite(value):
        score = math.inf
    elif std > 0.0:
        score = abs(value - mean) / std
    else:
        score = 0.0 if value == mean else math.inf
    return Judgement(code, name, "scalar", score, z, score <= z, value, mean, std, samples=len(values))


def distribution_judgement(code, name, samples, pooled, significance):
    """The two-sample Kolmogorov-Smirnov test of `samples` against `pooled` (Smirnov's
    asymptotic distribution, so that p and the limit D come from one formula).

    Why this test: neither P(f/<f>) (roughly exponential above the mean) nor the contacts per
    ball (small integers) has a closed form to fit, so the test must be free of any assumed
    distribution; KS compares the whole CDFs, is most sensitive where most samples lie (a
    shift or a change of width), and gives p from D and the two counts alone. Its null
    assumes independent samples, and a packing's forces are correlated along its chains;
    measured, twelve tests of a second ensemble of the same physics against the first gave p
    from 0.16 to 1, none below 0.01. On integers, ties make it conservative (p too large:
    fewer false alarms, less power). Anderson-Darling (anderson_ksamp) weighs the tails more,
    but SciPy clips its p-value to [0.001, 0.25] unless it runs permutations."""
    from scipy.stats import kstwo, ks_2samp

    samples, pooled = np.asarray(samples, dtype=float), np.asarray(pooled, dtype=float)
    if not len(samples) or not len(pooled):
        return Judgement(code, name, "distribution", math.nan, math.nan, False, significance=significance,
                         samples=len(samples), pooled=len(pooled))
    test = ks_2samp(samples, pooled, method="asymp")
    size = round(len(samples) * len(pooled) / (len(samples) + len(pooled)))
    return Judgement(code, name, "distribution", float(test.statistic), float(kstwo.isf(significance, size)),
                     bool(test.pvalue >= significance), p_value=float(test.pvalue), significance=significance,
                     samples=len(samples), pooled=len(pooled))


def judge(code, measures, ensemble, statistics):
    """The Judgements of one code's BulkMeasures against the ensemble's (a list of
    BulkMeasures), with the z and significance of `statistics`: every scalar and
    distribution the ensemble measured."""
    out = [scalar_judgement(code, name, measures.scalars.get(name, math.nan),
                            [member.scalars[name] for member in ensemble], statistics.z)
           for name in ensemble[0].scalars]
    out += [distribution_judgement(code, name, measures.distributions.get(name, np.zeros(0)),
                                   np.concatenate([member.distributions[name] for member in ensemble]),
                                   statistics.significance)
            for name in ensemble[0].distributions]
    return out
