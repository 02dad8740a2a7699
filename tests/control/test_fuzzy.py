"""The fuzzy engine against pyfuzzylite (a test-only oracle) and docs/paper.md's properties.

Oracle set-up (pyfuzzylite 7.1.1, ``import fuzzylite as fl``), built here from
docs/paper.md (E2, U5, U6), independently of fsmc_pin.control.fuzzy:

* Table 1: two inputs with seven sets (Triangle inside, Ramp shoulders NB/PB
  that stay at 1 beyond +-1), 49 rules "if s is A and ds is B then u is C"
  with C = clamp(i + j), conjunction Minimum, and a Takagi-Sugeno output with
  seven Constant terms -1..1 defuzzified by WeightedAverage. WeightedAverage
  sums over every *activated rule* (not over aggregated terms), which is the
  center average over the 49 rules; no aggregation operator is involved.
* Supervisor: one input (same sets), a Mamdani output on [0, 1] with the
  Triangles Z, S, M, B (peaks 0, 1/3, 2/3, 1), rules "if s is NB or s is PB
  then kf is B" etc., disjunction Maximum, implication Minimum, aggregation
  Maximum. pyfuzzylite's own Centroid is a midpoint rule whose error is
  ~1/resolution^2 at each kink of the aggregated set, so it cannot reach
  1e-9 at a usable cost. The exact reference is therefore pyfuzzylite's
  *aggregated fuzzy set* (its sets, rules and operators) integrated by
  scipy.integrate.quad (adaptive Gauss-Kronrod, tolerance 1e-13), compared
  to 1e-9; pyfuzzylite's Centroid itself is compared at resolution 20000
  to its own error bound.
"""

from __future__ import annotations

import fuzzylite as fl
import numpy as np
import pytest
from scipy import integrate

from fsmc_pin.control import fuzzy
from fsmc_pin.errors import InputError

LABELS = ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]


def _input_terms():
    third = 1.0 / 3.0
    terms = [fl.Ramp("NB", -2 * third, -1.0)]
    for k in range(-2, 3):
        c = k * third
        terms.append(fl.Triangle(LABELS[k + 3], c - third, c, c + third))
    terms.append(fl.Ramp("PB", 2 * third, 1.0))
    return terms


def _table_engine():
    eng = fl.Engine(name="fsmc_table")
    eng.input_variables = [
        fl.InputVariable(name="s", minimum=-1.0, maximum=1.0, terms=_input_terms()),
        fl.InputVariable(name="ds", minimum=-1.0, maximum=1.0, terms=_input_terms()),
    ]
    eng.output_variables = [
        fl.OutputVariable(
            name="u",
            minimum=-1.0,
            maximum=1.0,
            defuzzifier=fl.WeightedAverage("TakagiSugeno"),
            terms=[fl.Constant(f"o{k}", k / 3.0) for k in range(-3, 4)],
        )
    ]
    rules = []
    for i in range(-3, 4):
        for j in range(-3, 4):
            k = min(max(i + j, -3), 3)
            rules.append(f"if s is {LABELS[i + 3]} and ds is {LABELS[j + 3]} then u is o{k}")
    eng.rule_blocks = [
        fl.RuleBlock(
            name="table1",
            conjunction=fl.Minimum(),
            activation=fl.General(),
            rules=[fl.Rule.create(r, eng) for r in rules],
        )
    ]
    return eng


def _supervisor_engine(resolution=20000):
    third = 1.0 / 3.0
    eng = fl.Engine(name="supervisor")
    eng.input_variables = [
        fl.InputVariable(name="s", minimum=-1.0, maximum=1.0, terms=_input_terms())
    ]
    eng.output_variables = [
        fl.OutputVariable(
            name="kf",
            minimum=0.0,
            maximum=1.0,
            aggregation=fl.Maximum(),
            defuzzifier=fl.Centroid(resolution),
            terms=[
                fl.Triangle(name, c - third, c, c + third)
                for name, c in zip("ZSMB", (0.0, third, 2 * third, 1.0))
            ],
        )
    ]
    rules = [
        "if s is NB or s is PB then kf is B",
        "if s is NM or s is PM then kf is M",
        "if s is NS or s is PS then kf is S",
        "if s is Z then kf is Z",
    ]
    eng.rule_blocks = [
        fl.RuleBlock(
            name="supervisor",
            disjunction=fl.Maximum(),
            implication=fl.Minimum(),
            activation=fl.General(),
            rules=[fl.Rule.create(r, eng) for r in rules],
        )
    ]
    return eng


@pytest.fixture(scope="module")
def table_oracle():
    eng = _table_engine()

    def f(s, ds):
        eng.input_variable("s").value = float(s)
        eng.input_variable("ds").value = float(ds)
        eng.process()
        return eng.output_variable("u").value

    return f


@pytest.fixture(scope="module")
def supervisor_oracle():
    """(exact centroid of pyfuzzylite's aggregated set, pyfuzzylite's own Centroid)."""
    # process() also defuzzifies: a coarse Centroid keeps it cheap where only
    # the aggregated set is used; the fine one runs on a few points only.
    coarse = _supervisor_engine(resolution=10)
    fine = _supervisor_engine(resolution=20000)

    def exact(s):
        coarse.input_variable("s").value = float(s)
        coarse.process()
        agg = coarse.output_variable("kf").fuzzy
        # Where the integrand may have a kink: every edge of every output
        # triangle at every activation degree, the vertices and the crossings
        # of neighbouring edges (quad refines anyway; this only spares it the
        # round-off of bisecting towards a kink).
        third = 1.0 / 3.0
        kinks = {
            c + d * third * (1 - a.degree)
            for a in agg.terms
            for c in (0, third, 2 * third, 1)
            for d in (-1, 1)
        }
        kinks |= {k / 6.0 for k in range(7)}
        pts = sorted(x for x in kinks if 0.0 < x < 1.0)
        opts = dict(epsabs=1e-14, epsrel=1e-13, limit=400, points=pts)
        area = integrate.quad(agg.membership, 0.0, 1.0, **opts)[0]
        moment = integrate.quad(lambda x: x * agg.membership(x), 0.0, 1.0, **opts)[0]
        return moment / area

    def centroid(s):
        fine.input_variable("s").value = float(s)
        fine.process()
        return fine.output_variable("kf").value

    return exact, centroid


def _points(rng, n, lim=1.6):
    grid = np.linspace(-lim, lim, 25)  # contains +-1 and points beyond
    peaks = fuzzy.INPUT_PEAKS
    return np.concatenate([rng.uniform(-lim, lim, n), grid, peaks, [-np.inf, np.inf, 1e6]])


# -- Table 1 -----------------------------------------------------------------
def test_table_matches_pyfuzzylite(table_oracle):
    rng = np.random.default_rng(1)
    s = _points(rng, 150)
    ds = _points(rng, 150)
    pts = [(a, b) for a, b in zip(s, rng.permutation(ds))]
    g = np.linspace(-1.4, 1.4, 15)
    pts += [(a, b) for a in g for b in g]
    pts = [(a, b) for a, b in pts if np.isfinite(a) and np.isfinite(b)]  # fl: no inf
    ref = np.array([table_oracle(a, b) for a, b in pts])
    s, ds = np.array(pts).T
    np.testing.assert_allclose(fuzzy.fsmc_table(s, ds), ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fuzzy.fsmc_table_reference(s, ds), ref, rtol=0, atol=1e-9)


def test_table_anti_diagonal_at_the_peaks():
    for i in range(-3, 4):
        for j in range(-3, 4):
            expect = min(max(i + j, -3), 3) / 3.0
            assert fuzzy.fsmc_table(i / 3.0, j / 3.0) == pytest.approx(expect, abs=1e-12)
            # shoulders: beyond +-1 the outer sets stay fully active
            if abs(i) == 3 and abs(j) == 3:
                assert fuzzy.fsmc_table(2.5 * i, 7.0 * j) == pytest.approx(expect, abs=1e-12)


def test_table_is_odd_monotone_and_zero_on_the_anti_diagonal():
    x = np.linspace(-1.5, 1.5, 181)
    S, D = np.meshgrid(x, x, indexing="ij")
    f = fuzzy.fsmc_table(S, D)
    np.testing.assert_allclose(fuzzy.fsmc_table(-S, -D), -f, atol=1e-15)
    assert np.all(np.diff(f, axis=0) >= -1e-12)  # nondecreasing in s
    assert np.all(np.diff(f, axis=1) >= -1e-12)  # nondecreasing in ds
    assert np.all(np.abs(f) <= 1.0)
    np.testing.assert_allclose(fuzzy.fsmc_table(x, -x), 0.0, atol=1e-15)
    # not trivially flat: strictly increasing along the diagonal inside (-1, 1)
    # (the table saturates once i + j reaches +-3, i.e. |s| = |ds| >= 1/2)
    inner = x[np.abs(x) < 0.49]
    assert np.all(np.diff(fuzzy.fsmc_table(inner, inner)) > 0)


def test_table_on_ds_zero_has_the_sign_eq27_needs():
    # u_f = -table, so s * u_f <= 0 with equality only at s = 0 (when ds = 0).
    s = np.linspace(-3, 3, 601)
    u_f = -fuzzy.fsmc_table(s, 0.0)
    assert np.all(s * u_f <= 0)
    assert np.all(s[s != 0] * u_f[s != 0] < 0)
    # ... but it fails where |ds| > |s| with opposite signs (the docs' table)
    assert 0.2 * -fuzzy.fsmc_table(0.2, -0.8) > 0


def test_table_shapes_and_errors():
    assert isinstance(fuzzy.fsmc_table(0.1, 0.2), float)
    a = np.linspace(-1, 1, 24).reshape(2, 3, 4)
    out = fuzzy.fsmc_table(a, 0.3)
    assert out.shape == (2, 3, 4)
    np.testing.assert_allclose(out, fuzzy.fsmc_table_reference(a, 0.3), atol=1e-15)
    assert fuzzy.fsmc_table(a.T, a.T).shape == (4, 3, 2)  # non-contiguous input
    assert fuzzy.fsmc_table([0.1, 0.2], [[0.0], [0.5]]).shape == (2, 2)
    with pytest.raises(InputError, match="'ds' is NaN"):
        fuzzy.fsmc_table([0.0, 0.1], [0.0, np.nan])
    with pytest.raises(InputError, match="not numeric"):
        fuzzy.fsmc_table("abc", 0.0)


# -- supervisor --------------------------------------------------------------
@pytest.mark.slow
def test_supervisor_matches_exact_centroid_of_pyfuzzylite_set(supervisor_oracle):
    rng = np.random.default_rng(2)
    s = _points(rng, 60)
    s = s[np.isfinite(s)]
    exact_of, centroid_of = supervisor_oracle
    exact = np.array([exact_of(x) for x in s])
    np.testing.assert_allclose(fuzzy.supervisor_gain(s), exact, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fuzzy.supervisor_gain_reference(s), exact, rtol=0, atol=1e-9)
    # pyfuzzylite's own midpoint-rule Centroid at its resolution limit: 20000
    # cells on [0, 1], a handful of kinks each worth ~ slope jump * dx^2 / 8.
    few = np.array([0.0, 0.1, 0.25, -0.4, 0.5, 0.77, -0.9, 1.2])
    fl_centroid = np.array([centroid_of(x) for x in few])
    np.testing.assert_allclose(fuzzy.supervisor_gain(few), fl_centroid, rtol=0, atol=1e-8)


def test_supervisor_range_symmetry_and_ends():
    assert fuzzy.supervisor_gain(0.0) == pytest.approx(1 / 9, abs=1e-15)
    assert fuzzy.supervisor_gain(0.0) == pytest.approx(0.11, abs=0.002)
    for x in (1.0, -1.0, 1.5, -40.0, np.inf, -np.inf):
        assert fuzzy.supervisor_gain(x) == pytest.approx(8 / 9, abs=1e-15)
    x = np.linspace(-1.5, 1.5, 3001)
    kf = fuzzy.supervisor_gain(x)
    np.testing.assert_array_equal(fuzzy.supervisor_gain(-x), kf)
    assert kf.min() >= 1 / 9 - 1e-15 and kf.max() <= 8 / 9 + 1e-15
    # a growing distance to the surface raises the gain
    half = kf[x >= 0]
    assert np.all(np.diff(half) >= -1e-12)
    # at the input peaks only one output set fires: its centroid
    for k, c in enumerate((1 / 9, 1 / 3, 2 / 3, 8 / 9)):
        assert fuzzy.supervisor_gain(k / 3.0) == pytest.approx(c, abs=1e-12)


def test_supervisor_shapes_and_errors():
    assert isinstance(fuzzy.supervisor_gain(0.3), float)
    a = np.linspace(-2, 2, 30).reshape(5, 6)
    assert fuzzy.supervisor_gain(a).shape == (5, 6)
    assert fuzzy.supervisor_gain_reference(a).shape == (5, 6)
    with pytest.raises(InputError, match="NaN"):
        fuzzy.supervisor_gain([0.1, np.nan])


def test_input_memberships_partition_of_unity():
    x = np.linspace(-2, 2, 401)
    mu = fuzzy.input_memberships(x)
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0, atol=1e-15)
    assert np.all((mu > 0).sum(axis=-1) <= 2)


def test_engine_hot_path_matches_public_functions():
    rng = np.random.default_rng(3)
    s, ds, z = rng.uniform(-1.5, 1.5, (3, 7))
    table = np.empty(7)
    kf = np.empty(7)
    fuzzy._engine(s, ds, z, table, kf)
    np.testing.assert_allclose(table, fuzzy.fsmc_table_reference(s, ds), atol=1e-15)
    np.testing.assert_allclose(kf, fuzzy.supervisor_gain_reference(z), atol=1e-15)
    with pytest.raises(InputError, match="supervisor"):
        fuzzy._engine(s, ds, np.full(7, np.nan), table, kf)


def test_where_eq27_fails_are_the_two_wedges():
    # docs/paper.md E3: s u_f > 0 exactly where s, ds have opposite signs and |ds| > |s|
    x = np.linspace(-1, 1, 201)
    S, D = np.meshgrid(x, x, indexing="ij")
    su = S * -fuzzy.fsmc_table(S, D)
    wedge = (S * D < 0) & (np.abs(D) > np.abs(S) + 1e-9)
    assert np.all(su[wedge] > 0)
    assert np.all(su[~wedge] <= 1e-15)
    # on ds = 0 the table is the identity inside [-1, 1]: s u_f = -s^2, not -|s|
    np.testing.assert_allclose(fuzzy.fsmc_table(x, 0.0), x, atol=1e-15)


@pytest.mark.subprocess
def test_importing_the_controllers_does_not_import_numba():
    # numba takes ~1 s to import; it is loaded on the first fuzzy evaluation only.
    import subprocess
    import sys

    code = "import sys, fsmc_pin.control; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
