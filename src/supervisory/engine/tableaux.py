"""Butcher tableaux as validated data: DOP853 and Dormand–Prince 5(4) with their dense output.

A :class:`Tableau` checks itself when it is built: the rows of ``A`` sum to
``C``, ``A`` is strictly lower triangular, the weights satisfy every order
condition (one per rooted tree) up to the method's order, the embedded
error estimators have the orders they claim, and the dense-output weights
``b(θ)`` satisfy the order conditions of the continuous extension at several
``θ``.  A tableau with a wrong coefficient is rejected with
:class:`TableauError`.

The coefficients are those of Hairer's DOP853 / DOPRI5 codes (as used by
scipy's ``DOP853`` and ``RK45`` solvers), written out literally so that the
numba engine does not import scipy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = ["Tableau", "TableauError", "DOP853", "DOPRI5", "TABLEAUX", "get_tableau", "rooted_trees"]

DENSE_POLY = 0
"""Dense output ``y(θ) = y0 + h Σ_k (K^T P)[:, k] θ^(k+1)`` (DOPRI5)."""
DENSE_DOP853 = 1
"""Dense output of DOP853: Hairer's nested form in ``θ`` and ``1 - θ`` with coefficients ``D``."""


class TableauError(ValueError):
    """A Butcher tableau that fails its own consistency or order checks."""


@lru_cache(maxsize=None)
def rooted_trees(order: int) -> tuple:
    """All rooted trees with ``order`` nodes, each a sorted tuple of its subtrees.

    ``()`` is the single node; there are 1, 1, 2, 4, 9, 20, 48, 115 trees of
    orders 1..8.
    """
    if order == 1:
        return ((),)
    out = set()
    for t in rooted_trees(order - 1):
        for g in _grow(t):
            out.add(g)
    return tuple(sorted(out, key=repr))


def _canon(children) -> tuple:
    return tuple(sorted(children, key=repr))


def _grow(t):
    """Every tree obtained from ``t`` by adding one leaf somewhere."""
    yield _canon(t + ((),))
    for i, c in enumerate(t):
        for g in _grow(c):
            yield _canon(t[:i] + (g,) + t[i + 1:])


def _tree_order(t) -> int:
    return 1 + sum(_tree_order(c) for c in t)


def _gamma(t) -> int:
    g = _tree_order(t)
    for c in t:
        g *= _gamma(c)
    return g


def _stage_weights(A: np.ndarray, t, memo: dict | None = None) -> np.ndarray:
    """``g(t)``: the per-stage vector with ``b · g(t) = 1/γ(t)`` as order condition."""
    if memo is not None and t in memo:
        return memo[t]
    v = np.ones(A.shape[0])
    for c in t:
        v = v * (A @ _stage_weights(A, c, memo))
    if memo is not None:
        memo[t] = v
    return v


@lru_cache(maxsize=None)
def _gammas(order: int) -> tuple:
    return tuple(float(_gamma(t)) for t in rooted_trees(order))


def order_defects(A: np.ndarray, b: np.ndarray, order: int, theta: float = 1.0) -> list[tuple]:
    """Largest violation of the order conditions ``b · g(t) = θ^|t| / γ(t)`` per order.

    Returns ``[(p, max defect over trees of order p), ...]`` for ``p = 1..order``.
    """
    out = []
    memo: dict = {}
    for p in range(1, order + 1):
        trees = rooted_trees(p)
        G = np.array([_stage_weights(A, t, memo) for t in trees])
        d = np.abs(G @ b - theta ** p / np.array(_gammas(p)))
        out.append((p, float(d.max())))
    return out


def _ro(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


# --- DOP853 coefficients (Hairer; identical to scipy.integrate._ivp.dop853_coefficients) ---
_DOP853_A = (
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259, 0.0, 0.0, 0.0, 0.0),
    (0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298, 0.0, 0.0, 0.0),
    (0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325, 0.0, 0.0),
    (-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987, 0.0),
)

_DOP853_C = (
    0.0,
    0.05260015195876773,
    0.0789002279381516,
    0.1183503419072274,
    0.2816496580927726,
    0.3333333333333333,
    0.25,
    0.3076923076923077,
    0.6512820512820513,
    0.6,
    0.8571428571428571,
    1.0,
    1.0,
    0.1,
    0.2,
    0.7777777777777778,
)

_DOP853_B = (
    0.054293734116568765,
    0.0,
    0.0,
    0.0,
    0.0,
    4.450312892752409,
    1.8915178993145003,
    -5.801203960010585,
    0.3111643669578199,
    -0.1521609496625161,
    0.20136540080403034,
    0.04471061572777259,
)

_DOP853_E3 = (
    -0.18980075407240762,
    0.0,
    0.0,
    0.0,
    0.0,
    4.450312892752409,
    1.8915178993145003,
    -5.801203960010585,
    -0.4226823213237919,
    -0.1521609496625161,
    0.20136540080403034,
    0.02265179219836082,
    0.0,
)

_DOP853_E5 = (
    0.01312004499419488,
    0.0,
    0.0,
    0.0,
    0.0,
    -1.2251564463762044,
    -0.4957589496572502,
    1.6643771824549864,
    -0.35032884874997366,
    0.3341791187130175,
    0.08192320648511571,
    -0.022355307863886294,
    0.0,
)

_DOP853_D = (
    (-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894),
    (10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408),
    (19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279),
    (-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564),
)



@dataclass(frozen=True)
class Tableau:
    """An explicit embedded Runge–Kutta pair with a continuous extension, checked on construction.

    Parameters
    ----------
    name : str
    order : int
        Order of the propagated solution (``B``).
    error_order : int
        Order used in the step-size exponent ``-1 / (error_order + 1)``.
    n_stages : int
        Number of stages of the step (the FSAL stage ``f(t + h, y_new)`` is
        stage ``n_stages``; dense-output stages follow it).
    A : array_like, shape (S, S)
        Strictly lower-triangular coefficients of all ``S`` stages (step,
        FSAL, extra dense-output stages).  Row ``n_stages`` must equal ``B``.
    C : array_like, shape (S,)
        Nodes; ``C[i] = Σ_j A[i, j]``.
    B : array_like, shape (n_stages,)
        Weights of the solution.
    E : tuple of array_like, each shape (n_stages + 1,)
        Error estimators ``B - B̂`` (over the stages and the FSAL stage).
    error_orders : tuple of int
        Order of each embedded solution ``B̂ = B - E[i]``.
    dense_kind : int
        :data:`DENSE_POLY` or :data:`DENSE_DOP853`.
    dense : array_like
        ``P`` (shape ``(n_stages + 1, k)``) or ``D`` (shape ``(4, S)``).
    dense_order : int
        Order of the continuous extension.
    """

    name: str
    order: int
    error_order: int
    n_stages: int
    A: np.ndarray
    C: np.ndarray
    B: np.ndarray
    E: tuple
    error_orders: tuple
    dense_kind: int
    dense: np.ndarray
    dense_order: int
    tol: float = field(default=1e-11, repr=False)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        A, C, B = _ro(self.A), _ro(self.C), _ro(self.B)
        E = tuple(_ro(e) for e in self.E)
        D = _ro(self.dense)
        set_("A", A), set_("C", C), set_("B", B), set_("E", E), set_("dense", D)
        s, S, tol = self.n_stages, A.shape[0], self.tol
        if A.ndim != 2 or A.shape[1] != S or C.shape != (S,) or S <= s:
            raise TableauError(f"{self.name}: A must be square (S, S) with S > n_stages and C of shape (S,)")
        if B.shape != (s,):
            raise TableauError(f"{self.name}: B must have shape ({s},), got {B.shape}")
        if not np.all(np.isfinite(A)) or not np.all(np.isfinite(B)) or not np.all(np.isfinite(C)):
            raise TableauError(f"{self.name}: coefficients must be finite")
        if np.any(np.triu(A) != 0.0):
            raise TableauError(f"{self.name}: A must be strictly lower triangular (explicit method)")
        rs = np.abs(A.sum(axis=1) - C)
        if rs.max() > tol:
            i = int(np.argmax(rs))
            raise TableauError(f"{self.name}: row {i} of A sums to {A[i].sum()!r}, not C[{i}] = {C[i]!r}")
        if np.max(np.abs(A[s, :s] - B)) > tol or abs(C[s] - 1.0) > tol:
            raise TableauError(f"{self.name}: stage {s} must be the FSAL stage f(t + h, y_new) (row = B, c = 1)")
        self._check_order(A[:s, :s], B, self.order, 1.0, "B")
        if len(E) != len(self.error_orders) or not E:
            raise TableauError(f"{self.name}: one error order per estimator is needed")
        Bx = np.concatenate([B, [0.0]])
        for k, (e, p) in enumerate(zip(E, self.error_orders)):
            if e.shape != (s + 1,):
                raise TableauError(f"{self.name}: E[{k}] must have shape ({s + 1},)")
            self._check_order(A[:s + 1, :s + 1], Bx - e, p, 1.0, f"B - E[{k}]")
            if p >= self.order:
                raise TableauError(f"{self.name}: embedded order {p} must be below the order {self.order}")
        if self.dense_kind == DENSE_POLY:
            if D.ndim != 2 or D.shape[0] != s + 1:
                raise TableauError(f"{self.name}: P must have shape ({s + 1}, k)")
        elif self.dense_kind == DENSE_DOP853:
            if D.shape != (4, S):
                raise TableauError(f"{self.name}: D must have shape (4, {S})")
        else:
            raise TableauError(f"{self.name}: unknown dense_kind {self.dense_kind!r}")
        if np.max(np.abs(self.dense_weights(1.0) - np.concatenate([B, np.zeros(S - s)]))) > tol:
            raise TableauError(f"{self.name}: the dense output does not reproduce y_new at θ = 1")
        if np.max(np.abs(self.dense_weights(0.0))) != 0.0:
            raise TableauError(f"{self.name}: the dense output does not reproduce y_old at θ = 0")
        for th in (0.2, 0.5, 0.8):
            self._check_order(A, self.dense_weights(th), self.dense_order, th, f"b(θ={th})")

    def _check_order(self, A, b, order, theta, what):
        for p, d in order_defects(A, b, order, theta):
            if d > self.tol:
                raise TableauError(f"{self.name}: weights {what} violate an order-{p} condition by {d:.3g}")

    @property
    def n_all_stages(self) -> int:
        """Number of stages including the FSAL and dense-output stages."""
        return int(self.A.shape[0])

    def dense_weights(self, theta: float) -> np.ndarray:
        """Weights ``b(θ)`` over all stages with ``y(t0 + θh) = y0 + h Σ_i b_i(θ) k_i``."""
        s, S = self.n_stages, self.n_all_stages
        th = float(theta)
        if self.dense_kind == DENSE_POLY:
            P = self.dense
            w = np.zeros(S)
            w[:s + 1] = P @ (th ** np.arange(1, P.shape[1] + 1))
            return w
        # DOP853: F0 = Δy, F1 = h f0 - Δy, F2 = 2Δy - h (f1 + f0), F3.. = h D K;
        # y = y0 + θ(F0 + (1-θ)(F1 + θ(F2 + (1-θ)(F3 + θ(F4 + (1-θ)(F5 + θ F6))))))
        by = np.zeros(S)
        by[:s] = self.B
        f0 = np.zeros(S)
        f0[0] = 1.0
        f1 = np.zeros(S)
        f1[s] = 1.0
        rows = [by, f0 - by, 2.0 * by - f1 - f0] + [self.dense[k] for k in range(4)]
        w = np.zeros(S)
        for i, r in enumerate(reversed(rows)):
            w = w + r
            w = w * (th if i % 2 == 0 else 1.0 - th)
        return w

    def kernel_arrays(self) -> tuple:
        """``(A, C, B, E0, E1, dense)`` as contiguous float arrays for the compiled step kernel."""
        c = lambda a: np.array(a, dtype=float, order="C")  # noqa: E731  (writable copies)
        e1 = self.E[1] if len(self.E) > 1 else np.zeros_like(self.E[0])
        return c(self.A), c(self.C), c(self.B), c(self.E[0]), c(e1), c(self.dense)


def _dop853() -> Tableau:
    s = 12
    A = np.array(_DOP853_A, dtype=float)
    A[s, :] = 0.0
    A[s, :s] = _DOP853_B  # the FSAL stage f(t + h, y_new)
    return Tableau(
        name="DOP853", order=8, error_order=7, n_stages=s, A=A, C=np.array(_DOP853_C), B=np.array(_DOP853_B),
        E=(np.array(_DOP853_E5), np.array(_DOP853_E3)), error_orders=(5, 3), dense_kind=DENSE_DOP853,
        dense=np.array(_DOP853_D), dense_order=7,
    )


def _dopri5() -> Tableau:
    s = 6
    A = np.zeros((7, 7))
    A[1, 0] = 1 / 5
    A[2, :2] = [3 / 40, 9 / 40]
    A[3, :3] = [44 / 45, -56 / 15, 32 / 9]
    A[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
    A[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
    B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
    A[6, :6] = B
    C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
    E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
    P = np.array([
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ])
    return Tableau(
        name="DOPRI5", order=5, error_order=4, n_stages=s, A=A, C=C, B=B, E=(E,), error_orders=(4,),
        dense_kind=DENSE_POLY, dense=P, dense_order=4,
    )


DOP853 = _dop853()
"""Dormand–Prince 8(5,3) with its 7th-order dense output (Hairer's DOP853; scipy's ``DOP853``)."""
DOPRI5 = _dopri5()
"""Dormand–Prince 5(4) with its 4th-order dense output (scipy's ``RK45``)."""

TABLEAUX = {"DOP853": DOP853, "DOPRI5": DOPRI5}
_ALIASES = {"RK45": "DOPRI5", "DOPRI45": "DOPRI5", "dopri5": "DOPRI5", "dop853": "DOP853"}


def get_tableau(method: str) -> Tableau:
    """The tableau of ``method`` (``"DOP853"`` or ``"DOPRI5"``, alias ``"RK45"``); ``KeyError`` if unknown."""
    return TABLEAUX[_ALIASES.get(method, method)]
