"""Error control: choose (NT, NS) from an a posteriori error estimate.

``rotortfe.periodic(system, tol=...)`` and ``rotortfe.floquet(system, tol=...)``
land here.  Both solve a cheap pilot discretization, estimate its error from the
solution itself, predict the cheapest (NT, NS) whose estimate meets ``tol``,
solve that, and repeat until the estimate of the last solve meets ``tol`` (a
trial is accepted as soon as its own estimate does).

The periodic estimator (one solve, local bubble problems)
---------------------------------------------------------
:func:`rotortfe.estimate.bubble_correction` solves, element by element, the
error equation B(e, v) = R(v) of the discrete solution restricted to the next
two hierarchical bubbles (Legendre degrees NS and NS+1, zero at the element
ends): NT independent systems of 2 ND unknowns, no global solve.  The
estimate is

    2 * max_nodes |e_b| / max |q_h|

(the factor 2 covers the spread below).  Measured on the development
problems (random 1-3 DOF systems, Eq. 49, blade_chain; 1194 meshes with true
errors between 1e-11 and 1e-3, NT = 1 and 2): true / (max_nodes |e_b| / max|q_h|)
is 0.83 to 2.7 in 98 % of the cases with NT = 1 and 0.91 to 1.4 with NT = 2;
the worst cases are 4.8 and 3.0 (coarse, pre-asymptotic meshes).  The end velocities q'
(Eq. 41, superconvergent) are more accurate than the nodal displacements
once the estimate is below ~1e-3 -- except where M^-1 amplifies the error of the
end momentum: a light DOF (M = diag(1, eps)) returned q' errors up to 78 (relative)
for tol = 1e-4 at eps = 1e-10, 5.8e-6 for tol = 1e-6 at eps = 1e-8, with estimates of
2e-8 and 2e-13.  So the change of the end velocities that the bubble correction
implies through the end momentum (2 M^-1 B(e_b, G_(NS-1)) / max(max|q'|, 2 pi / T max|q|),
:func:`rotortfe.estimate.bubble_correction` with ``end_velocities``) is computed as
well.  On smooth problems it estimates the error of a quantity the scheme does not
return (the true q' errors were 0.1 of it on coarse meshes, down to 1e-5 on fine ones) and it stays near the
displacement estimate: at most 7.0x it over the 1872 trials of the study sets below
(median 0.91); above 10x it is taken as the estimate.  The light DOF then meets
tol for eps = 1e-2 ... 1e-6 and tol = 1e-4 ... 1e-8 (true 1.5e-9 for tol 1e-6 at
eps = 1e-6, was 5.9e-8).  Below that the end velocities are limited by roundoff: a
light DOF's end momentum is the small difference of its element's momentum balance
(terms T_d ~ h (|K| |q| + |C| |q'| + |F|)), so q' carries ~eps (|M^-1| T)_d, which
falls like h, not with NS.  That floor (x _VELOCITY_ROUNDOFF = 8) is part of the estimate,
and a trial above tol / 2 sets the least NT of the next one.  Measured (this system,
tol 1e-4, 1e-6, 1e-8): eps = 1e-8 meets all three (the last at (1159, 6); before, 6.1e-8
for tol 1e-8 was returned); eps = 1e-10 meets 1e-4 and 1e-6 (3.2e-7 at (1159, 6)) and
gives up at 1e-8 (before: 1.3e-4 returned for 1e-4, gave up at the others).  The maxima of
|C|, |K|, |F| in T_d are taken over 64 samples of the period (over 16 when this was first
measured, eps = 1e-10 then missed tol 1e-6: 7.2e-6 at (1177, 9)).  The local systems are not counted in
``cost`` (they are not trial solves: 2 ND NT unknowns in total, against the
NS ND NT of the trial).  For the decay used by the prediction, sigma is half
the log ratio of the bubble coefficients to the last two Legendre
coefficients of q_h.

This replaced an estimate from the Legendre tail of q_h alone
(0.1 * max(|a_(NS-1)|, |a_(NS-2)|) / max|q_h|), whose ratio to the true error
spread over 1.1 decades (10 % to 90 %) for NT > 1 and needed a 100x safety
margin in the prediction.

The Floquet estimator (dual-weighted residual)
----------------------------------------------
The exponents depend on the element-end states only, which converge about
twice as fast as the interior (superconvergence); their error is a product of
the residual of the discrete solution and the error of the adjoint, not the
local error itself.  :func:`rotortfe.estimate.transition_correction` forms it:
for each element, the residual of the 2ND local homogeneous solutions on the
two bubbles, and the bubble correction of the 2ND discrete adjoints, which
solve the transposed interior system of the condensation with the trial's LU
factors (two triangular solves per element, no new factorization, no new
unknowns).  Their products estimate T_e - T_e,h; chained with the transfer
matrices they estimate Phi - Phi_h, and first-order perturbation of the
multipliers (:func:`rotortfe.estimate.exponent_errors`) gives |eta_h - eta| of
every exponent.  The estimate is 2 times the largest of them (4 times for NT = 1,
whose raw estimate spreads twice as wide).  Measured on the
development, fresh and hold-out problems (NT = 1..3, errors between 1e-12 and
1e-3): the true error of the worst exponent is 0.46 to 3.8 times the raw
estimate in 98 % of the cases with NT = 1 (worst 10) and 0.72 to 1.6 with
NT > 1 (worst 5.4).  The Legendre-tail estimate it replaced (0.1 sqrt(A) t_F^2,
t_F the tail of the homogeneous solutions, A an eigenvalue-conditioning factor,
x30 for NT = 1) spread over about 3 decades (10 % to 90 %).  The trial solves
take the banded condensation when the DOF coupling is narrow, as
:func:`rotortfe.floquet` does (its gbtrf factors serve the transposed solves).
``floquet(tol=1e-8)`` takes 6.3 ms for Eq. 49 (two trials, (1, 5) and (1, 19), of 0.4 ms each;
the rest is the two dual-weighted estimates, the roundoff floors and the data check), 36 ms for
blade_chain(20) and 1.2 s for blade_chain(100), 0.6 s of which is the omega of the pilot (16
eigenvalue problems of the 200 x 200 state matrix), against 0.10 s for a fixed solve on the mesh
it ends on (measured 2026-12-18 with OPENBLAS_NUM_THREADS=1 on an idle 2-core machine; this docstring
said 1.0 ms, 8 ms and 0.38 s before, measured on another day).

The stability margin alone (``floquet(tol=..., bound='max_real')``)
--------------------------------------------------------------------
``tol`` then bounds |max Re eta_h - max Re eta|.  The estimate is the largest per-exponent
estimate among the exponents that can hold the largest real part
(:func:`_margin_candidates`: an exponent whose upper bound, through its multiplier, stays below
the lower bound of the largest cannot), times MAX_REAL_SAFETY = 2.5 on top of the factors 2 and 4.
A per-exponent estimate is noisier than their maximum: the dominant exponent's error can fall
unevenly with NS (random 1-4 DOF system, T = 20, on (2, 15) and (2, 17): estimates 8.7e-9 and
2.3e-10, true errors 1.9e-8 and 1.1e-9), and with the factor 1 that case returned 1.13e-9 for
tol = 1e-9.  Measured with the factor 2.5 (``python benchmarks/floquet_max_real.py``, ``--seeds
300:340`` for the fresh systems): on the six sets of the table below (1168 cases), 0
above tol (worst 0.75 tol; 1.4 % more unknowns than with 1); on 40 fresh "broad" systems (seeds
300-339, 320 cases) 2 above tol, both on one element: 1.09e-8 for 1e-8 (a 1-DOF system whose two
real multipliers, 0.163 and 0.173, nearly coincide: the raw estimate at (1, 20) is 17x low) and
1.68e-5 for 1e-5 ((1, 23), 29x low).  On those 40 systems bound='all' returned the first of them
too (1 of 271 above tol) and refused 49 cases as below the roundoff floor, where 'max_real'
refused none.

Prediction and search
---------------------
The pilot is one element: (NT, NS) = (1, 7) for periodic; for floquet
(1, round(4 + omega T / 2 pi)), omega the largest |eigenvalue| of the state
matrix over the period (the homogeneous solutions oscillate that fast, and the
cheapest Floquet mesh was measured to grow with omega; the forced response
depends more on the forcing, and omega did not help there).  For an analytic
solution the error on an element of length h scales like h^k and decays like
exp(sigma k) in the degree k:

    log E(NT', NS') = log E + sigma (NS' - NS) + p (NS' - 1) log(NT / NT')

with E the estimate and p = 0.8 for periodic (the h^k gain is not fully
realized on the first refinements) and 1.4 for floquet (whose error goes like
the square of a local one).  From the pilot, sigma is the pilot's fitted decay
clamped to 0.7 to 1.0 per degree (periodic) or, for floquet, a prior
1.6 - 0.2 omega T / 2 pi clipped to 1.2 to 1.6 per degree (the pilot's own decay
did not predict the later one, correlation 0.4; omega did, -0.5: slowly
oscillating systems converge faster); the prediction aims at tol * 0.1.  From the second trial on, sigma is the
decay *observed* between the last two trials at the same NT (else that of the
pilot), clamped to 0.7 to 3 (periodic) or 1 to 6 per degree (floquet), aimed
at tol * 0.3.  The next trial is the cheapest candidate (NT' * NS' unknowns
per DOF, NT' in 1..nt_max, NS' in 4..24) costlier than the last trial and
predicted to meet its target.  ``cost`` counts the unknowns NS*ND*NT of every
trial solve.  The search parameters (:data:`PERIODIC_SEARCH`,
:data:`FLOQUET_SEARCH`) and the factors 2 and 4 were tuned on the development, fresh
and hold-out sets below, with an offline replay of the search over tabulated
meshes.

Measured cost (total unknowns of all trials / the cheapest fixed (NT, NS), NT
1..64, NS 2..24, whose true error meets tol; tol = 1e-4, 1e-5, ..., 1e-11),
reproduced by ``python benchmarks/error_control.py`` (1-2 minutes; the problem
sets are defined there):

=====================================  ==============  ==============
problem set (problems x 8 tolerances)  periodic         floquet
                                       median / worst   median / worst
=====================================  ==============  ==============
development (9: 6 random, Eq. 49 x2,   1.64 / 2.05      1.67 / 2.00
blade_chain nd=2)                      (1 of 72 > 2)    (0 of 72 > 2)
fresh (11: 8 random, Eq. 49 x2,        1.46 / 2.06      1.57 / 2.38
blade_chain nd=3)                      (2 of 88)        (1 of 88)
hold-out (26: 20 random, Eq. 49 x4,    1.52 / 2.57      1.55 / 2.62
blade_chain nd=4, 5)                   (6 of 208)       (6 of 208)
final (34: 30 random, Eq. 49 x3,       1.52 / 2.61      1.56 / 2.92
blade_chain nd=3) [1]                  (12 of 272)      (12 of 272)
new (36: 30 random, Eq. 49 x4,         1.52 / 2.62      1.58 / 3.96
blade_chain nd=2, 4) [1]               (16 of 288)      (14 of 288)
broad (30 random 1-4 DOF systems of    1.95 / 3.22      2.12 / 3.40 [3]
a wider family) [2]                    (104 of 240)     (137 of 231)
=====================================  ==============  ==============

True error <= tol in every case of the table.  (Re-measured after a numpy 2.4 defect in
np.negative(out=) was worked around, which had corrupted the meshes of NT = 1, NS = 8: before,
hold-out floquet 5 of 208, new periodic worst 2.57, new floquet 12 of 288.)  With the Legendre-tail
estimates the columns read: periodic 1.68 / 2.18 (7 > 2), 1.56 / 2.15 (4),
1.59 / 2.44 (22), 1.60 / 2.61 (36), 1.59 / 2.96 (35); floquet 1.73 / 2.33 (6),
1.69 / 2.44 (7), 1.63 / 3.00 (18), 1.59 / 2.33 (9), 1.65 / 2.92 (34).
[1] not used for tuning: "final" was evaluated once for each estimator,
"new" was made after both were chosen.  One exception: the omega prior of
floquet (chosen on the tuning sets) first ran with the factor 2 at NT = 1 too,
and "new" then had one case above tol (random 9401, tol 1e-7, true 1.2e-7 at
(1, 16), an NT = 1 estimate 2.7x optimistic); the factor 4 for NT = 1 (chosen
from the measured NT = 1 spread, checked on the tuning sets) removed it.  The
dual-weighted estimate with a fixed prior of 1.2 per degree read 1.73 / 2.11
(3), 1.58 / 1.90 (0), 1.56 / 2.19 (6), 1.55 / 3.87 (12), 1.58 / 3.96 (24).

[2] ``python benchmarks/error_control.py --sets broad`` (about 2 minutes; not in the default
run): made on 2026-12-18 after the search and its parameters were fixed, and not tuned on
(``broad_system`` there: T in {1, pi, 2 pi, 20}, modes ringing 0.3 to 10 times a period,
damping ratios 0.01 to 0.5, coefficients with 1 to 4 harmonics and forcing with 1 to 5).  No
returned result is above tol.  The cost target is missed far more often there than on the
sets above (43 % and 59 % of the cases against 4 %): on these problems the one-element pilot
(1, 7) is further from the asymptotic regime, its prediction misses more often, and a miss
costs a third trial.  The estimator is not the limit: a search that knew every mesh's
estimate would keep 0 of the 104 periodic cases above 2x, and 1 of the 116 returned floquet
ones (``error_control_replay.py --sets broad``, which leaves out the guards: 116, not 118).  A safer first prediction (``safety_pilot`` 0.01 instead of 0.1) brings the broad
periodic cases above 2x from 104 to 83, but the other sets' from 37 to 204 of 928; a pilot
sized by the fastest mode (NS = 7 + omega T / 2 pi) made the broad set worse (121), and
taking the safer prediction only after a pilot estimate above 1e-2 (or a decay below 0.5 per
degree) traded the same way (broad 81 to 104, the others 131 to 177): the pilots of the two
families look alike (median estimate 0.28 and 0.20).  Measured in the replay, none adopted.
[3] Of the 240 floquet cases, 28 are refused as below the roundoff floor of the exponents
(ConvergenceError): 9 correctly (no fixed mesh of the grid meets tol), 19 where one does --
the floor (:func:`rotortfe.estimate.exponent_roundoff`) is a bound, above the errors that
fixed meshes reach on strongly damped modes (broad 126 and 129: floors 3.7e-7 and 1.8e-7,
fixed meshes 2e-8 and 1.3e-8 from the reference, |Lambda| down to 2e-4 and 9e-8).  Those 19 count among the
137 above 2x (118 returned results are; the worst of them is 3.40); the other 9 are left out of
the ratio columns.

The 2x target of issue 5 is met in the median but not in every case: the
cheapest fixed mesh is a single element of 10-24 nodes (or two of 14-24), so
the pilot alone is 0.2-0.7 of it.  With a perfect second trial (the cheapest
mesh whose estimate meets tol, found by hindsight) no periodic case of the
development, fresh and hold-out sets would exceed 1.73, and over all five sets
and both kinds 1 of the 70 cases above 2 would stay above
(``benchmarks/error_control_replay.py`` prints it): what is left is the
prediction from the pilot, not the estimator.  A search that instead picks the
candidate of least expected cost (cost x (1 + 1.15 P(miss)), P from a normal
spread of the pilot's prediction error, 1.4 and 2.1 log units as measured on the
tuning sets for periodic and floquet) was tried in the replay
(``benchmarks/error_control_expected_cost.py``): on 35 problems made for the
test (280 cases per kind, seeds 9701-9730 and five models) it gave
2 and 11 cases above 2 against 3 and 12, medians 1.45 and 1.58 against 1.52 and
1.56 -- too little for a second search rule, not adopted.  A second trial that misses (slowly converging
problems, an unresolved pilot) costs a third one; one that overshoots by a few
NS, or picks NT = 2 where NT = 1 was cheaper, ends at 2.05-2.6.  For floquet
the decay after the pilot varies most (1.0 to 1.9 per degree, 10 % to 90 %):
most cases above 2 are a second trial that misses by a small factor, followed
by a third 2-3 nodes larger (2.4-2.9); one random problem needs four trials
(3.96).

Limits (documented, measured on fresh random problems, not proven)
------------------------------------------------------------------
* The periodic estimate is of the local error.  Near resonance (a multiplier
  near 1, small rcond of I - Phi_h, see :mod:`rotortfe.periodic`) the periodic
  solution amplifies the error of that multiplier by 1 / |1 - Lambda|, which no
  local estimate sees.  So when a trial is about to be accepted with rcond below
  ``rotortfe.periodic.RESONANCE_CHECK`` (0.1), the amplified multiplier error
  (:func:`rotortfe.estimate.resonance_amplification`, one extra condensation) is
  added to the estimate, and so is its roundoff floor; when only that floor
  exceeds tol, a :class:`~rotortfe.errors.ConvergenceError` names it.  Measured
  on q'' + c q' + w^2 q = cos w psi (forced at resonance), tol = 1e-4, 1e-8, 1e-10:
  c = 1e-9 and 1e-6 returned true errors of 1.7e-6 and 7.5e-9 for tol = 1e-8 and
  1e-10 with estimates below 1e-15 before; now they raise (floors 4e-5 and
  3e-8), and every returned case has its true error below tol (c = 1e-9 ... 1e-2).
  Undamped resonances (c = 0, w = 1, 2, 3, 5) raise NoUniquePeriodicSolution,
  except w = 5 at tol = 1e-2: the pilot (1, 7) meets tol with rcond 1.5, its
  multipliers too coarse to come near 1, and is returned (q0 = -0.087 for a
  problem with no periodic solution).  Problems with rcond >= 0.1 pay nothing.
* The bubble estimate assumes the element degree is past the pre-asymptotic
  regime, where the Legendre coefficients of an oscillation exp(i omega psi) on an
  element of length h start to fall off, at degree ~ omega h / 2.  Lightly damped
  modes ringing several times per period break that on a single element:
  a gyroscopic 6-DOF system (modes at 6 /rev) gave estimate 8e-5 at (1, 22) for
  tol = 1e-4, true error 2e-3; of 9 such systems x 5 tolerances (1e-4 ... 1e-8) 2
  (ND = 6) and 24 (ND = 10) ended above tol, up to 25x.  So a trial is accepted, and
  a candidate tried, only if NS - 1 >= pi omega h / 2 pi + ``PERIODIC_SEARCH["resolve"]``
  (5 degrees), omega the largest |Im lambda| of the state matrix among its lightly
  damped eigenvalues (|Re lambda| < |Im lambda|, ``_oscillation_cycles``); a cheap
  norm bound of it (``_cycles_bound``) decides first, and the eigenvalues (8
  points; 0.16 s for ND = 100) are computed only when the bound is not met.  After
  it: 0 of 45 above tol in both sets (worst 0.93 and 0.96 of tol), and 0 of 40 on
  fresh seeds with ND = 4 and 12, gyroscopic factor 1 and 3 (0, 1, 7 and 29 of 40 before).
  No case of the table above changed (their modes ring slowly).  The test is
  made only for periodic C or K: with constant coefficients the response holds the
  forcing's harmonics alone (q'' + 0.1 q' + 1e6 q = cos psi at tol 1e-8: (2, 21), true
  error 4e-11, where resolving the 1000 /rev ringing would take (175, 24)).  The price
  that remains: a lightly damped fast mode of a periodic system that the harmonics do
  not reach is resolved anyway.
* The safety factors are measured, not bounds.  A black-box probe (2026-12-17: 270 random
  systems, ND 1-5, T 0.3-10, damping ratios 0.002-1.5, gyroscopic terms, forcing up to 6 /rev,
  plus 24 made by hand, each at tol 1e-4 ... 1e-10) found two returned cases above tol, both
  on one element.  periodic, tol 1e-4: true error 1.006e-4 at (1, 24), the raw bubble
  estimate 2.16x low against the factor 2 (4 DOFs, modes up to 5.9 /rev, T = 7).  floquet,
  tol 1e-6: true 1.66e-6 at (1, 21), estimate 5.3e-7.  There the dual-weighted correction of
  Phi_h is 2.6x low (its error falls unevenly with NS, 1.8e-6, 2.1e-6, 6.2e-7 at NS = 20, 21,
  22), and a nearly double multiplier pair (-0.91 +- 0.022i) amplifies it: 12.6x low against
  the factor 4 for NT = 1 (2 DOFs, T = 7, damping ratio 0.05).  Neither is in the table's sets.
* Data the Gauss rule cannot integrate.  Both estimates evaluate C, K and F at
  (nearly) the trial's own Gauss points, so they cannot see data that varies too
  fast for the element: one element of 7 points aliases cos 7 psi into a mean force,
  and a soft spring (q'' + 0.01 q' + 1e-3 q = cos 7 psi) turned it into q0 = 413 where
  the response is -0.0204 -- true error 2e4 for tol = 1e-4, estimate 6e-5; K = 1e-4 +
  3e-4 cos 10 pi psi (T = 1) on (1, 4) was called unstable (max Re eta +7.4e-4, exact
  -1.01e-3).  So before a trial is accepted, :func:`data_error` compares the Legendre
  moments of degrees 0 .. DATA_DEGREE of C, K and F on every element by the trial's rule
  with a finer rule: 2 NQ + DATA_EXTRA points, or more where the data's harmonics
  (:func:`data_harmonics`, from an FFT of samples over the period) span a larger angle on an
  element (:func:`fine_rule`; a stiffness pulse 0.03 wide fell between the points of both
  rules of (1, 13), which returned 0.15 off for tol 1e-4).  These moments load the modes q = a + b psi
  that only K and C hold, so their error is amplified by the response
  (:func:`_periodic_amplification`, :func:`_floquet_amplification`: ~||Kbar^-1|| times
  the loads, 4.9e4 for the soft spring above, ~3 for Eq. 49; a mean stiffness small against
  K's variation, as for K = delta + cos psi, counts at most MEAN_STIFFNESS_SPREAD = 100 times
  below it).  If error x amplification
  exceeds DATA_TRIGGER * tol, the trial's mesh is solved again with the finer rule
  (counted in ``cost``), and the trial is accepted only if the result changed by at most
  tol; otherwise the later candidates must resolve the data.  When the amplified roundoff
  of the moments (DATA_ROUNDOFF) alone exceeds tol, ConvergenceError says so (K = 1e-4
  against cos 24 pi psi, T = 1: amplification 5.7e7, floor 5.7e-8; the search had
  returned 1.3e-7 for tol = 1e-8).  On fresh problems of this kind (75 periodic cases: soft
  and stiff springs forced at 3 ... 12 /rev, T = 1 and 2 pi, tol 1e-4 ... 1e-8; 20 Floquet
  cases: K varying at 2 ... 9 /rev, tol 1e-4 ... 1e-10) 72 and 20 returned cases met tol
  and 3 periodic ones raised that floor (1.9e-8 ... 5.7e-8 for tol 1e-8); before, 16 and 7
  had missed tol, by up to 3e7.  No case of the table above needed the check (it is
  unchanged); the moments cost two evaluations of the coefficients per accepted trial
  (Eq. 49: periodic(tol=1e-8) 3.2 against 2.4 ms).
* Smoothness is assumed.  For coefficients with a kink or step *inside* an
  element the Legendre coefficients decay algebraically, the next degrees do
  not carry the error and the estimate can be optimistic by orders of
  magnitude: M q'' + 0.2 q' + (1.5 + 0.5 |sin psi|) q = cos psi (kink at psi = pi)
  with tol = 1e-4 ended at NT = 1, NS = 23 with estimate 5e-5 and true error
  8e-3.  The data check above now catches this one (a finer rule changes the
  response by 8e-3; the search goes on to (2, 14), true error 3e-9), but a kink
  whose moments the two rules integrate alike would pass.  The slow decay is not a usable signal (smooth problems showed observed
  decays down to 0.2 per degree from a coarse pilot, the kink 0.37).  For such
  coefficients give nt and ns with the kinks at element ends, or, for kinks at
  k T / m, ``nt_multiple=m`` (the kink above: ``nt_multiple=2`` ends at (2, 12),
  estimate 1.8e-7, true error 8.7e-8).  A system linearized about a discrete
  periodic solution on m elements (``rotortfe.studies.flaplag.linearized``) has
  such kinks (q' of the solution jumps at its element ends): flap-lag at
  mu = 0.1 to 0.4, tol = 1e-8, ended 1.5 to 90 times above tol with the default.
  With ``nt_multiple=8`` it met tol, but the reverse-flow kinks of the blade
  loads stay inside the elements and the estimate was 200 to 1e5 times
  optimistic there (tol was met because the search overshot); for the flap-lag
  blade use fixed meshes, as the book does.
* The factors are calibrated on smooth test problems, not proven: on coarse
  meshes (estimate > 1e-3), and for floquet at NT = 1, the raw estimates were
  optimistic by up to 5x and 10x.  The Floquet estimate is first order in the
  error: for nearly defective multipliers (a double multiplier split by the
  discretization) it can be far off; the distance to the exponents of
  Phi_h + (Phi - Phi_h)_estimated is taken as well.  Ill-conditioned multipliers
  are limited by roundoff, not by the mesh: the estimate includes the floor of
  :func:`rotortfe.estimate.exponent_roundoff`, and once the discretization
  estimate meets tol but twice the floor does not, a
  :class:`~rotortfe.errors.ConvergenceError` is raised (the
  critically damped q'' + 2 q' + q = 0, floor 2e-8 where the search stops (it grows as the double
  multiplier is resolved: 4e-8 at (4, 8), 4e-7 at (8, 12)), meets tol = 1e-4 and
  refuses 1e-8).
* Roundoff is not in the periodic estimate (except near resonance, for light DOFs and
  for data that amplify it, above): the true error has a floor of ~1e-14 relative for the
  periodic response (q'' + 0.1 q' + 4 q = cos psi, NS = 10: 2e-15 at NT = 16, 1.2e-14 at
  NT = 2048, where it grew like NT^2 to 1.7e-9 before the condensation worked with
  displacements relative to each element's start, :func:`rotortfe.marching._condense`)
  and ~1e-12 for the exponents (more when the eigenvalues are ill conditioned), below
  which the estimate keeps falling while the error does not.
  Hence tol below 1e-11 raises :class:`~rotortfe.errors.InputError`.
* NS is kept in [4, 24] and NT <= ``nt_max``; if no candidate meets tol a
  :class:`~rotortfe.errors.ConvergenceError` is raised.
"""

import math
import warnings
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as npleg

from . import _validate
from .basis import nodes as _nodes
from .errors import AccuracyWarning, ConvergenceError, InputTypeError
from .estimate import (
    ROUNDOFF_ABSOLUTE,
    bubble_correction,
    exponent_errors,
    exponent_roundoff,
    resonance_amplification,
    transition_correction,
)
from .floquet import FloquetResult, eigenvalue_bound, floquet_decomposition, state_eigenvalues
from .periodic import _METHODS, RCOND_MIN, RESONANCE_CHECK, PeriodicResult, periodic_linear
from .systems import LinearSystem, inverse_mass

__all__ = [
    "FLOQUET_SEARCH",
    "NS_RANGE",
    "PERIODIC_SEARCH",
    "FLOQUET_BOUNDS",
    "FLOQUET_OPTIONS",
    "SEARCH_OPTIONS",
    "AdaptiveFloquetResult",
    "AdaptivePeriodicResult",
    "data_error",
    "data_harmonics",
    "fine_rule",
    "floquet_adaptive",
    "periodic_adaptive",
    "periodic_estimate",
]

#: The options of the search that periodic(tol=) and floquet(tol=) pass on (see periodic_adaptive).
SEARCH_OPTIONS = ("nt_max", "nt_multiple")
#: ``floquet(tol=...)`` also takes ``bound`` (:func:`floquet_adaptive`)
FLOQUET_OPTIONS = SEARCH_OPTIONS + ("bound",)
#: what ``floquet(tol=..., bound=...)`` bounds: every exponent, or the largest real part (stability)
FLOQUET_BOUNDS = ("all", "max_real")

#: NS range of the comparison grid of the tests; candidates use NS in [_NS_MIN, NS_RANGE[1]].
NS_RANGE = (2, 24)
_NS_MIN = 4
_S_PERIODIC = 2.0  # periodic estimate = _S_PERIODIC * the bubble correction at the nodes (module docstring)
_EXTRA = 2  # bubbles per element of the periodic estimate
_S_FLOQUET = 2.0  # floquet estimate = _S_FLOQUET * the dual-weighted estimate (module docstring) ...
_S_FLOQUET_NT1 = 4.0  # ... and this for a single element, whose raw estimate spreads twice as wide
_MAX_TRIALS = 12
_VELOCITY_GATE = 10.0  # end-velocity estimate / displacement estimate above which the former is used
#: Roundoff floor of the end velocities, in units of eps (|M^-1| T)_d / max|q'|, T_d = h max(sum_b
#: |K_db| max|q_b| + |C_db| max|q'_b| + |F_d|) the terms of an element's momentum balance: a light
#: DOF's P_end is their small difference, and q' = M^-1 P_end (Eq. 34).  Measured true / (eps ...)
#: on random 2-3 DOF systems with a DOF of mass 1e-6 and 1e-8 on 6 meshes: 0.27 ... 2.6.
_VELOCITY_ROUNDOFF = 8.0

#: Data resolution ("Limits" in the module docstring): the Legendre moments of degrees 0 ..
#: DATA_DEGREE of C, K and F on every element, by the trial's Gauss rule and by one of
#: 2 NQ + DATA_EXTRA points, may differ by at most DATA_TRIGGER * tol / amplification (relative
#: to the largest |entry| of each); a trial above it is accepted only if the solve with the
#: finer rule agrees to tol.
DATA_DEGREE = 2
DATA_EXTRA = 8
#: The finer rule's size follows the data's harmonics above this fraction of the largest (a
#: narrow stiffness pulse fell between the points of both rules: (1, 13) was 0.15 off for tol
#: 1e-4, data_error 1.2e-6), sampled with up to DATA_SAMPLES_MAX points, and is at most DATA_FINE_MAX.
DATA_SPECTRUM = 1e-10
DATA_SAMPLES_MAX = 4096
DATA_FINE_MAX = 512
DATA_TRIGGER = 0.1
#: The relative roundoff of the low moments of resolved data (measured 6e-16 ... 1.4e-14 for
#: Eq. 49); amplified (see _periodic_amplification), it is a floor of the error.
DATA_ROUNDOFF = 1e-15
#: The most that the mean stiffness Kbar may count for below K's variation in the amplifications:
#: rho(|Kbar^-1| |K|) is capped at this ("Limits" in the module docstring).
MEAN_STIFFNESS_SPREAD = 100.0

#: Search parameters (module docstring), tuned on the development, fresh and hold-out sets.
#: pilot: (a, b, c), the pilot is (1, round(a + b log10(1/tol) + c omega T / 2 pi)), omega the
#: largest |eigenvalue| of the state matrix over the period (rad^-1);
#: safety_pilot: a prediction from the pilot aims at tol * safety_pilot;
#: safety: the same for a prediction from a later trial;
#: decay_pilot: the decay per degree (log units) of the estimate assumed from the pilot: its
#: own fitted decay clamped to this range;
#: decay: the range of the decay observed between later trials;
#: h_power: the fraction of the h^k gain of a finer mesh counted on in a prediction;
#: resolve: a trial is accepted (and a candidate tried) only if NS - 1 >= pi omega h / 2 pi + resolve,
#: omega the fastest lightly damped mode (None: no such test; "Limits" in the module docstring).
PERIODIC_SEARCH = {
    "pilot": (7, 0.0, 0.0),
    "safety_pilot": 0.1,
    "safety": 0.3,
    "decay_pilot": (0.7, 1.0),
    "decay": (0.7, 3.0),
    "h_power": 0.8,
    "resolve": 5.0,
}
#: Floquet: the exponent error converges about twice as fast as the nodal error (end-state
#: superconvergence), hence the larger decays and h_power.  The decay assumed from the pilot is
#: a prior, decay_prior = (a, b, lo, hi): a - b omega T / 2 pi clipped to [lo, hi] (slowly
#: oscillating systems converge faster; measured correlation -0.5).
FLOQUET_SEARCH = {**PERIODIC_SEARCH, "pilot": (4, 0.0, 1.0), "decay_pilot": (1.2, 1.6), "decay": (1.0, 6.0), "h_power": 1.4,
                  "decay_prior": (1.6, 0.2, 1.2, 1.6), "resolve": None}


@dataclass(frozen=True, eq=False, repr=False)
class AdaptivePeriodicResult(PeriodicResult):
    """A :class:`~rotortfe.periodic.PeriodicResult` chosen by error control.

    Extra attributes
    ----------------
    tol : float
        The requested bound on max_nodes |q_h - q| / max|q| (and on q' at the element ends,
        relative to max(max|q'|, 2 pi / T max|q|): :func:`rotortfe.reference.periodic_error`).
    error_estimate : float
        The a posteriori estimate of that error for this solution (module docstring).
    cost : int
        Total unknowns NS*ND*NT over all trial solves, this one included.
    trials : tuple of (int, int, float)
        (NT, NS, estimate) of every trial, in order.
    """

    tol: float = None
    error_estimate: float = None
    cost: int = None
    trials: tuple = ()


@dataclass(frozen=True, eq=False, repr=False)
class AdaptiveFloquetResult(FloquetResult):
    """A :class:`~rotortfe.floquet.FloquetResult` chosen by error control.

    Extra attributes as :class:`AdaptivePeriodicResult`, and ``bound`` (str): what ``tol`` and
    ``error_estimate`` bound (absolute, 1/rad) -- 'all': max_k |eta_h,k - eta_k|; 'max_real':
    |max_k Re eta_h,k - max_k Re eta_k|, the error of the stability margin (``max_real``).
    """

    tol: float = None
    error_estimate: float = None
    cost: int = None
    trials: tuple = ()
    bound: str = "all"


@lru_cache(maxsize=64)
def _to_legendre(ns):
    """Matrix taking nodal values (NS,) to Legendre coefficients (NS,)."""
    return np.linalg.inv(npleg.legvander(_nodes(ns), ns - 1))


def _coefficients(element_nodes):
    """|Legendre coefficients| per element and degree, max over trailing axes: (NT, NS)."""
    ns = element_nodes.shape[1]
    a = np.einsum("kj,ej...->ek...", _to_legendre(ns), element_nodes)
    return np.abs(a).reshape(a.shape[0], ns, -1)


def periodic_estimate(system, result):
    """The error estimate of a :class:`PeriodicResult` by hierarchical bubbles (module docstring).

    Returns
    -------
    (estimate, sigma) : float, float
        ``estimate`` = 2 max_nodes |e_b| / max|q_h|, with e_b the bubble
        correction of :func:`rotortfe.estimate.bubble_correction`: the estimate
        of the relative nodal error of q (and of q' at the element ends).
        ``sigma`` (log units per degree, < 0) is the decay from the last two
        Legendre coefficients of q_h to the two bubble coefficients, for the
        prediction of finer meshes.  (0.0, -inf) if q_h = 0.
    """
    est, sigma, _ = _periodic_estimate(system, result, _data_extent(system))
    return est, sigma


def _periodic_estimate(system, result, extent):
    """(estimate, sigma) of :func:`periodic_estimate` and the end velocities' roundoff floor in it (0 for q_h = 0);
    without the floor for ``extent`` None (it needs the data sampled over the period: a third of the cost
    of the whole estimate of a nonlinear solution, whose warning threshold the floor never reaches)."""
    qmax = np.max(np.abs(result.q_nodes))
    if qmax == 0.0:
        return 0.0, -np.inf, 0.0
    c, at_nodes, dv = bubble_correction(system, result.element_nodes, extra=_EXTRA, end_velocities=True)
    est = _S_PERIODIC * float(np.max(np.abs(at_nodes))) / qmax
    vmax = max(float(np.max(np.abs(result.qdot_ends))), 2 * np.pi / system.period * qmax)
    est_v = _S_PERIODIC * float(np.max(np.abs(dv))) / vmax
    if est_v > _VELOCITY_GATE * est:  # the end velocities lost their superconvergence (module docstring)
        est = est_v
    floor = 0.0 if extent is None else _velocity_roundoff(system, result, vmax, extent)
    est = max(est, floor)
    last = float(_coefficients(result.element_nodes)[:, -2:].max()) / qmax
    bubble = float(np.max(np.abs(c))) / qmax
    tiny = 1e-300
    sigma = 0.5 * (np.log(max(bubble, tiny)) - np.log(max(last, tiny)))
    return est, float(sigma), floor


def _velocity_roundoff(system, result, vmax, extent):
    """The roundoff floor of the end velocities relative to ``vmax`` (_VELOCITY_ROUNDOFF): ~1e-14 for ordinary
    masses, 1e-6 for a DOF of mass 1e-8 on one element."""
    qd, vd = np.abs(result.q_nodes).max(axis=0), np.abs(result.qdot_ends).max(axis=0)
    terms = system.period / result.nt * (extent.kabs @ qd + extent.cabs @ vd + extent.fabs)
    velocity = np.abs(inverse_mass(system.M)) @ terms
    return _VELOCITY_ROUNDOFF * float(np.finfo(float).eps) * float(velocity.max()) / vmax


def _predict(model, nt_new, ns_new, h_power=1.0):
    """Predicted log tail at (NT', NS') from the fit (log t, sigma, NT, NS) of one solve.

    The coefficients decay by sigma per degree and scale like h^k with the
    element length h: log t' = log t + sigma (NS' - NS) + h_power (NS' - 1) log(NT / NT').
    """
    log_t, sigma, nt, ns = model
    return log_t + sigma * (ns_new - ns) + h_power * (ns_new - 1) * np.log(nt / nt_new)


def _next_discretization(log_target, model, nt_max, tried, last_cost, h_power, nt_step=1, min_nt=None):
    """The cheapest (NT', NS') not tried, costlier than the last trial, predicted to meet log_target.

    Candidates: NT' in nt_step, 2 nt_step, ... <= nt_max, NS' in _NS_MIN..NS_RANGE[1]; ties in cost
    go to the larger NS'.  The prediction falls with NT' at fixed NS', so each NS' needs only its
    smallest NT' that meets the target (solved for, then checked with the same predicate).
    """
    log_t, sigma, nt, ns = model
    best = None
    for ns_new in range(_NS_MIN, NS_RANGE[1] + 1):
        slope = h_power * (ns_new - 1)  # d(prediction) / d(-log NT')
        excess = _predict(model, nt, ns_new, h_power) - log_target  # at NT' = NT
        with np.errstate(over="ignore"):
            guess = nt * np.exp(excess / slope)
        if not np.isfinite(guess) or guess > nt_max:
            continue
        # in units of nt_step: the smallest multiple above the guess and costlier than the last trial
        k = max(1, int(np.ceil(guess / nt_step)), (last_cost // ns_new) // nt_step + 1)
        while k > 1 and (k - 1) * nt_step > last_cost // ns_new and _predict(model, (k - 1) * nt_step, ns_new, h_power) <= log_target:
            k -= 1  # roundoff in the guess
        if min_nt is not None:  # the elements must resolve the fastest ringing mode
            least = min_nt(ns_new)
            if least is None or least > nt_max:
                continue
            k = max(k, -(-least // nt_step))
        while k * nt_step <= nt_max and (_predict(model, k * nt_step, ns_new, h_power) > log_target or (k * nt_step, ns_new) in tried):
            k += 1
        if k * nt_step > nt_max:
            continue
        key = (k * nt_step * ns_new, -ns_new)
        if best is None or key < best[0]:
            best = (key, (k * nt_step, ns_new))
    return None if best is None else best[1]


def _check(system, tol, nt_max, nt_multiple):
    if not isinstance(system, LinearSystem):
        raise InputTypeError(
            f"error control (`tol`) supports a rotortfe.LinearSystem, got {type(system).__name__}; "
            "give nt and ns instead."
        )
    system.check_periodic()
    return _check_tol(tol, nt_max, nt_multiple)


def _check_nq(nq):
    """A fixed ``nq`` of a search: every candidate NS (up to NS_RANGE[1]) needs nq >= NS - 1."""
    if nq is None:
        return None
    nq = _validate.count(nq, "nq", minimum=-(2**62))  # the type here; the range, with its reason, below
    if nq < NS_RANGE[1] - 1:
        # (nq = 3 failed mid-search with "`nq` must be >= ns - 1 = 6", an NS the caller never chose)
        raise _validate.InputError(
            f"`nq` must be >= {NS_RANGE[1] - 1} with `tol`, got {nq}: the search tries NS up to {NS_RANGE[1]}, "
            "and NS shape functions need nq >= NS - 1 Gauss points.  Leave nq=None (NQ = NS for every trial).")
    return nq


def _check_tol(tol, nt_max, nt_multiple):
    tol = _validate.real(tol, "tol", minimum=1e-11, maximum=0.1)
    nt_multiple = _validate.count(nt_multiple, "nt_multiple", minimum=1)
    nt_max = _validate.count(nt_max, "nt_max", minimum=nt_multiple)
    return tol, nt_max, nt_multiple


def _decay(model, previous, params):
    """(model for the prediction, safety): the decay per degree to extrapolate with.

    From the pilot alone: its fitted decay clamped to ``decay_pilot``, and
    ``safety_pilot``.  Later: the decay observed between this trial and the
    last one at the same NT if any (else this trial's fit), clamped to
    ``decay``, and ``safety``.
    """
    log_t, sigma, nt, ns, _power = model
    if not previous:
        lo, hi = params["decay_pilot"]
        return (log_t, float(np.clip(sigma, -hi, -lo)), nt, ns), params["safety_pilot"]
    same = [m for m in previous if m[2] == nt and m[3] < ns and np.isfinite(m[0])]
    if same and np.isfinite(log_t):
        m = max(same, key=lambda m: m[3])
        sigma = (log_t - m[0]) / (ns - m[3])
    lo, hi = params["decay"]
    return (log_t, float(np.clip(sigma, -hi, -lo)), nt, ns), params["safety"]


def _cycles(system):
    """omega T / 2 pi: the largest |eigenvalue| of the state matrix over the period, in cycles per period.

    16 samples (fewer change the pilot of 22 of the 116 study problems); computed once per
    search (ND = 100: 16 eigenvalue problems of 200 x 200, 0.2 s, against 31 ms for a Floquet solve).
    """
    return float(np.max(np.abs(state_eigenvalues(system, 16)))) * system.period / (2 * np.pi)


def _pilot(params, tol, cycles):
    """The first trial: one element, NS from the digits asked for and the fastest natural frequency.

    ``cycles`` is a callable giving :func:`_cycles` of the system (called only if needed).
    """
    base, slope, per_omega = params["pilot"]
    ns = base + slope * np.log10(1.0 / tol)
    if per_omega:
        ns += per_omega * cycles()
    return 1, int(np.clip(round(ns), _NS_MIN, NS_RANGE[1]))


def _floquet_prior(cycles):
    """The decay per degree of the Floquet estimate assumed after the pilot: a - b omega T / 2 pi, clipped."""
    a, b, lo, hi = FLOQUET_SEARCH["decay_prior"]
    return float(np.clip(a - b * cycles, lo, hi))


def _oscillation_cycles(system, points=8):
    """The fastest lightly damped oscillation, in cycles per period: max |Im lambda| T / 2 pi.

    Over the eigenvalues lambda of the state matrix at ``points`` points of the period with
    |Re lambda| < |Im lambda| (damping ratio below 1/sqrt 2): the modes that ring.  An
    overdamped fast mode (a light, damped DOF) has no oscillation for the periodic
    response to carry and is left out.
    """
    lam = state_eigenvalues(system, points)
    ringing = np.abs(lam.imag)[np.abs(lam.real) < np.abs(lam.imag)]
    return float(ringing.max(initial=0.0)) * system.period / (2 * np.pi)


def _cycles_bound(system, points=8):
    """An upper bound of every |eigenvalue| of the state matrix in cycles per period (:func:`rotortfe.floquet.eigenvalue_bound`)."""
    return eigenvalue_bound(system, points) * system.period / (2 * np.pi)


class _ResolutionGuard:
    """Accept a trial only if its elements resolve the fastest ringing mode (see "Limits").

    First against the cheap upper bound of ``_cycles_bound``; only when that is not
    met, against the eigenvalues (``_oscillation_cycles``, computed once), which then
    also restrict the later candidates (``min_nt``).  Problems whose trials the bound
    already clears pay O(ND^2) once.
    """

    def __init__(self, system, margin):
        self.system, self.margin = system, margin
        self.bound = _least_nt(_cycles_bound(system), margin)
        self.min_nt = None

    def accepts(self, nt, ns):
        if _at_least(self.bound, nt, ns):
            return True
        if self.min_nt is None:
            self.min_nt = _least_nt(_oscillation_cycles(self.system), self.margin)
        return _at_least(self.min_nt, nt, ns)


def _at_least(least, nt, ns):
    n = least(ns)
    return n is not None and nt >= n


def _least_nt(cycles, margin):
    """NS -> the least NT whose elements resolve ``cycles`` oscillations per period (None: no NT does).

    Resolved: NS - 1 >= pi cycles / NT + margin, i.e. the degree exceeds the half-angle
    omega h / 2 that an element spans by ``margin`` (see "Limits" in the module docstring).
    """
    def least(ns):
        spare = ns - 1 - margin
        if spare <= 0:
            return None
        return max(1, int(np.ceil(np.pi * cycles / spare - 1e-12)))
    return least


@lru_cache(maxsize=64)
def _moment_rule(nq):
    """Gauss points (nq,) and weights times P_0 .. P_DATA_DEGREE there (nq, DATA_DEGREE + 1) (leggauss: ~30 us)."""
    tau, w = npleg.leggauss(nq)
    weighted = w[:, None] * npleg.legvander(tau, DATA_DEGREE)
    for a in (tau, weighted):
        a.setflags(write=False)
    return tau, weighted


def _varying_data(system, forcing):
    """[(name, callable of psi)] of the coefficients C, K (and F) that depend on psi (constants are exact for any rule)."""
    parts = [("C", system._c, system.damping), ("K", system._k, system.stiffness)]
    if forcing:
        parts.append(("F", system._f, system.forcing))
    return [(name, values) for name, coefficient, values in parts if not coefficient.is_constant]


def _data_moments(system, nt, nq, forcing):
    """{name: (moments (NT, DATA_DEGREE + 1, n), scale)} of the non-constant C, K (and F) by nq Gauss points."""
    tau, weighted = _moment_rule(nq)
    psi = (system.period / nt * (np.arange(nt)[:, None] + 0.5 * (tau + 1.0))).reshape(-1)
    out = {}
    for name, values in _varying_data(system, forcing):
        v = values(psi).reshape(nt, nq, -1)
        out[name] = (np.einsum("qk,eqj->ekj", weighted, v), float(np.abs(v).max()))
    return out


def data_harmonics(system, forcing=True, level=None, samples=256):
    """The highest harmonic (cycles per period) of C, K (and F) above ``level`` (default DATA_SPECTRUM) of the largest.

    From the FFT of samples at ``samples``, twice as many, ... DATA_SAMPLES_MAX equally spaced points, doubled
    until the harmonics above 0.4 of the Nyquist one are below that level; data that never gets
    there (a kink or a jump) gives the last Nyquist harmonic.  Eq. 49: 2; a pulse
    exp(-((psi - 2) / 0.03)^2): ~330.
    """
    parts = _varying_data(system, forcing)
    if not parts:
        return 0
    n = samples
    while True:
        psi = system.period * np.arange(n) / n
        values = np.concatenate([v(psi).reshape(n, -1) for _, v in parts], axis=1)
        spectrum = np.abs(np.fft.rfft(values, axis=0)).max(axis=1)
        above = np.flatnonzero(spectrum > (DATA_SPECTRUM if level is None else level) * spectrum.max())
        top = int(above.max()) if above.size else 0
        if top < 0.4 * (n // 2) or n >= DATA_SAMPLES_MAX:
            return top
        n *= 2


def fine_rule(nq, nt, harmonics):
    """Gauss points of the finer rule of :func:`data_error` on NT elements: 2 NQ + DATA_EXTRA, or more
    for data whose harmonics span a larger angle a = pi harmonics / NT over an element (the
    Legendre coefficients of exp(i a tau) fall off from degree ~e a / 2), at most DATA_FINE_MAX."""
    a = np.pi * harmonics / nt
    return int(min(DATA_FINE_MAX, max(2 * nq + DATA_EXTRA, np.ceil((np.e * a / 2 + DATA_EXTRA) / 2) + nq)))


def data_error(system, nt, ns, nq=None, forcing=True, harmonics=None):
    """How well the trial's Gauss rule integrates the data: the largest relative error of the low moments.

    max over elements, degrees k = 0 .. DATA_DEGREE and entries of |int P_k d(psi)| by the NQ
    points of the trial against :func:`fine_rule` (2 NQ + DATA_EXTRA points, more for data with
    many harmonics, ``harmonics`` from :func:`data_harmonics`), relative to max |d| of that
    coefficient (C, K, F each).  Smooth data resolved by the element gives roundoff (Eq. 49 on
    (1, 16): 8e-15); data the rule aliases gives O(1): cos 7 psi on (1, 7) 0.83, whose aliased
    mean force made the response 2e4 off.  The error of these moments acts on the modes
    q = a + b psi that only the (possibly weak) K and C hold, so the response amplifies it.
    """
    nq = ns if nq is None else nq
    if harmonics is None:
        harmonics = data_harmonics(system, forcing)
    coarse = _data_moments(system, nt, nq, forcing)
    fine = _data_moments(system, nt, fine_rule(nq, nt, harmonics), forcing)
    worst = 0.0
    for name, (m, _) in coarse.items():
        mf, scale = fine[name]
        if scale > 0.0:
            worst = max(worst, float(np.abs(m - mf).max()) / scale)
    return worst


@dataclass(frozen=True)
class _DataExtent:
    """The data over the period at 64 samples: Kbar, the mean of K (ND, ND), and the entrywise maxima of
    |C|, |K| (ND, ND) and |F| (ND,).  Computed once per search (:func:`_data_extent`)."""

    Kbar: np.ndarray
    cabs: np.ndarray
    kabs: np.ndarray
    fabs: np.ndarray


def _data_extent(system, points=64):
    psi = np.linspace(0.0, system.period, points, endpoint=False)
    C, K, F = system.damping(psi), system.stiffness(psi), system.forcing(psi)
    return _DataExtent(K.mean(axis=0), np.abs(C).max(axis=0), np.abs(K).max(axis=0), np.abs(F).max(axis=0))


def _abs_inverse(A):
    """|A^-1| entrywise, or None if A is singular (or its inverse not finite)."""
    try:
        with np.errstate(all="ignore"):
            inv = np.abs(np.linalg.inv(A))
    except np.linalg.LinAlgError:
        return None
    return inv if np.isfinite(inv).all() else None


def _periodic_amplification(extent, r):
    """How much the response amplifies an error of the low moments of the data, relative to q_h.

    The moments' errors act as loads on q = a + b psi, which only K (and C) hold: relative
    errors eps of F, K and C load DOF i by about eps L_i, L_i = |F_i| + sum_j (|K_ij| max|q_j|
    + |C_ij| max|q'_j|) (maxima over the period), and move q by about eps |Kbar^-1| L, Kbar the
    mean stiffness.  The amplification is the largest of these per DOF relative to max|q_d| of
    that DOF, so that it does not depend on the units of the DOFs (an inf-norm of Kbar^-1 had
    1e10 for a 2-DOF system in units 1e-3 and 1e2).  A soft spring forced above its frequency
    (q'' + 0.1 q' + 1e-4 q = cos 10 pi psi, T = 1) has 1e7: a moment error of 1e-15 there is
    a response error of 1e-8.
    """
    Kbar, cabs, kabs, fabs = extent.Kbar, extent.cabs, extent.kabs, extent.fabs
    qd = np.abs(r.q_nodes).max(axis=0)
    if not qd.any():
        return 1.0
    vd = np.abs(r.qdot_ends).max(axis=0)
    inv = _abs_inverse(Kbar)
    spread = np.inf if inv is None else _spectral_radius(inv @ kabs)
    if not np.isfinite(spread):
        return 1.0  # (K = cos psi exactly: no mean stiffness, see below)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_dof = (inv @ (fabs + kabs @ qd + cabs @ vd)) / qd
    per_dof = per_dof[qd > 0]
    alpha = float(per_dof.max()) if np.isfinite(per_dof).all() else np.inf
    # a mean stiffness small against K's variation (K = delta + cos psi) does not set the
    # response to a mean load, the variation does: Kbar^-1 counts at most MEAN_STIFFNESS_SPREAD
    # times |K|^-1 (a cut-off at 1e8 refused tol 1e-8 for delta = 3e-8 ... 1e-7 ("floor"
    # 1.2e-7) where (2, 20) met 1.2e-11)
    return alpha * min(1.0, MEAN_STIFFNESS_SPREAD / spread) if spread > 0.0 else alpha


def _spectral_radius(A):
    return float(np.abs(np.linalg.eigvals(A)).max())


def _floquet_amplification(system, extent):
    """How much an exponent moves (1/rad) for a relative error of the low moments of C and K.

    A relative error eps of K shifts the frequencies sqrt(eig(M^-1 Kbar)) by about eps rho(|M^-1|
    |K|) / (2 omega_min), one of C the decay rates by eps rho(|M^-1| |C|) / 2 (rho the spectral
    radius, of the entrywise |.|: unchanged by a change of units of the DOFs).
    """
    Kbar, cabs, kabs = extent.Kbar, extent.cabs, extent.kabs
    minv = inverse_mass(system.M)
    stiff = _spectral_radius(np.abs(minv) @ kabs)
    omega2 = float(np.abs(np.linalg.eigvals(minv @ Kbar)).min())
    # (a mean stiffness small against K's variation, K = delta + cos psi: the frequencies are then
    # set by the variation, ~sqrt(rho(|M^-1| |K|)), counted down to 1 / MEAN_STIFFNESS_SPREAD of it)
    omega = np.sqrt(max(omega2, stiff / MEAN_STIFFNESS_SPREAD))
    stiff = 0.0 if stiff == 0.0 else stiff / (2.0 * omega)
    return stiff + _spectral_radius(np.abs(minv) @ cabs) / 2.0


class _DataGuard:
    """Accept a trial whose Gauss rule may misintegrate the data only after a check with a finer rule.

    ``amplification(result)`` (from the last trial whose estimate met tol) scales the limit of :func:`data_error`; ``check(result) -> change`` solves the trial's mesh
    again with the finer rule (:func:`fine_rule`) and returns the change of the result in the units of
    tol.  Once a trial has needed the check and failed it, later candidates must resolve the
    data (``least``).
    """

    def __init__(self, system, tol, nq, forcing, amplification, check, what):
        self.system, self.tol, self.nq, self.forcing, self.what = system, tol, nq, forcing, what
        self.amplification, self.check = amplification, check
        self.harmonics = data_harmonics(system, forcing)
        self.alpha = None
        self.errors = {}
        self.active = False

    def resolved(self, nt, ns, result=None):
        if result is not None or self.alpha is None:  # (from the trial at hand: a trial that aliases has a q_h far off)
            alpha = self.amplification(result)
            self.alpha = alpha if np.isfinite(alpha) else np.inf
            floor = self.alpha * DATA_ROUNDOFF
            if floor > self.tol:
                raise ConvergenceError(
                    f"{self.what}: the result is limited by roundoff to about {floor:.1e}, above tol = "
                    f"{self.tol:.1e}: it amplifies errors of the mean loads by about {self.alpha:.1e} (a soft "
                    "mean stiffness against loads or coefficients that vary fast), so roundoff in their "
                    "integrals alone exceeds tol; a finer mesh cannot help.",
                    residual=floor,
                )
        return self._error(nt, ns) <= DATA_TRIGGER * self.tol / max(1.0, self.alpha)

    def _error(self, nt, ns):
        key = (nt, ns)
        if key not in self.errors:
            self.errors[key] = data_error(self.system, nt, ns, self.nq, self.forcing, self.harmonics)
        return self.errors[key]

    def least(self, nt_max):
        """NS -> the least NT <= nt_max (doubling, then bisection) whose rule resolves the data, or None.

        Resolved to DATA_TRIGGER * tol / amplification, or to 10 DATA_ROUNDOFF where that is
        below roundoff (a trial there is still checked with the finer rule before acceptance).
        """
        limit = max(DATA_TRIGGER * self.tol / max(1.0, self.alpha), 10.0 * DATA_ROUNDOFF)

        def least(ns):
            hi = 1
            while self._error(hi, ns) > limit:
                if hi >= nt_max:
                    return None
                hi = min(2 * hi, nt_max)
            lo = hi // 2  # (not resolved, or 0)
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (lo, mid) if self._error(mid, ns) <= limit else (mid, hi)
            return hi
        return least


def _combined(*leasts):
    """The least NT that meets every one of ``leasts`` (None entries ignored; None if one gives None)."""
    leasts = [f for f in leasts if f is not None]
    if not leasts:
        return None

    def least(ns):
        values = [f(ns) for f in leasts]
        return None if any(v is None for v in values) else max(values)
    return least


class TrialFailed(Exception):
    """Raised by a search's ``solve`` when a trial mesh has no solution its solver reaches (``error``).

    The nonlinear search's pilot, one element, can be too coarse for Newton while every finer
    mesh converges (a strongly forced van der Pol oscillator: (1, 7) fails, (2, 8) converges);
    :func:`_search` then refines instead of giving up.
    """

    def __init__(self, error):
        super().__init__(str(error))
        self.error = error


#: Failed trials in a row (TrialFailed) after which the search gives up, raising the last error
MAX_FAILED_TRIALS = 3


def _search(solve, estimate, tol, nt_max, system, what, params, cycles=None, nt_multiple=1, data=None, least_nt=None):
    """The trial loop shared by periodic and floquet (``cycles``: see :func:`_pilot`).

    Every NT tried is a multiple of ``nt_multiple`` (the pilot: nt_multiple elements).  A trial
    whose solve raises :class:`TrialFailed` is recorded with estimate inf (its unknowns counted in
    the cost) and followed by one of twice its NT; after MAX_FAILED_TRIALS in a row the last
    error is raised, naming the meshes tried.
    """
    margin = params.get("resolve")
    # Only periodic coefficients pass energy to harmonics the forcing does not have: with constant
    # C and K the response holds the forcing's harmonics alone, which the estimate sees, and a
    # stiff spring ringing at 1000 /rev would cost 85x for nothing (q'' + 0.1 q' + 1e6 q = cos psi,
    # tol 1e-8: (2, 21) is right to 4e-11; resolving the ringing took (175, 24)).
    guard = None if margin is None or system.is_constant else _ResolutionGuard(system, margin)
    nt, ns = _pilot(params, tol, cycles or (lambda: _cycles(system)))
    nt *= nt_multiple
    tried = {}
    trials = []
    trials_models = []
    cost = 0
    reason = f"stopped after {_MAX_TRIALS} trials without meeting tol = {tol:.1e}"
    failed = 0
    missed = None
    for _ in range(_MAX_TRIALS):
        try:
            result = solve(nt, ns)
        except TrialFailed as exc:
            cost += nt * ns * system.nd  # (a trial solve like any other)
            tried[(nt, ns)] = np.inf
            trials.append((nt, ns, float("inf")))
            failed += 1
            if failed >= MAX_FAILED_TRIALS or 2 * nt > nt_max:
                error = exc.error
                raise type(error)(f"{what}: no solution found on the trial meshes (NT, NS) = "
                                  f"{', '.join(str(t[:2]) for t in trials if math.isinf(t[2]))}; the last one's "
                                  f"error: {error}", **_error_fields(error)) from error
            nt *= 2  # (a mesh too coarse for the solver: refine it)
            continue
        failed = 0
        cost += nt * ns * system.nd
        est, model, log_target = estimate(result)  # log_target: for a prediction at tol
        tried[(nt, ns)] = est
        trials.append((nt, ns, float(est)))
        # (an estimate of 0 is a zero response, exact on any mesh)
        if est <= tol and (est == 0.0 or guard is None or guard.accepts(nt, ns)):
            if est == 0.0 or data is None or data.resolved(nt, ns, result):
                return result, est, cost, tuple(trials)
            # the rule aliases the data, which the estimate (on the same data) cannot see
            change = data.check(result)
            cost += nt * ns * system.nd  # (the check is a solve of the same size)
            trials.append((nt, ns, float(max(est, change))))
            if change <= tol:
                return result, max(est, change), cost, tuple(trials)
            data.active = True
            missed = (nt, ns, est, change)  # for the message, should the search end without a result
        if model is None:
            reason = f"the estimate {est:.1e} gives nothing to refine from (tol = {tol:.1e})"
            break
        fit, safety = _decay(model, trials_models, params)
        trials_models.append(model)

        def candidate(min_nt, fit=fit, safety=safety, model=model, last=nt * ns):
            return _next_discretization(log_target + np.log(safety) * model[4], fit, nt_max, tried, last,
                                        params["h_power"], nt_multiple, min_nt)

        data_least = data.least(nt_max) if data is not None and data.active else None
        other = least_nt() if least_nt is not None else None  # (e.g. a roundoff floor that falls with h)
        nxt = candidate(_combined(None if guard is None else guard.min_nt, data_least, other))
        if guard is not None and nxt is not None and not guard.accepts(*nxt):
            nxt = candidate(_combined(guard.min_nt, data_least, other))  # a trial that could not be accepted would be wasted
        if nxt is None:
            reason = (f"no untried discretization with NS in [{_NS_MIN}, {NS_RANGE[1]}] and NT <= {nt_max} "
                      f"(multiples of {nt_multiple}) is predicted to meet tol = {tol:.1e}")
            break
        nt, ns = nxt
    if missed is not None:  # (a trial that met tol was refused by the data check: say why, and what helps)
        reason += (f".  The trial (NT, NS) = {missed[:2]} met tol by its estimate ({missed[2]:.1e}), but solved again "
                   f"with a finer Gauss rule it changed by {missed[3]:.1e} (listed after it): the rule misses features "
                   "of C, K or F, such as a kink or jump inside the elements, where the estimate, which assumes smooth "
                   "data, is not to be trusted.  For kinks at k T / m, nt_multiple=m puts them at element ends (the elements "
                   "are uniform), as do fixed nt, ns with nt a multiple of m")
    raise ConvergenceError(f"{what}: {reason}; trials (NT, NS, estimate): {trials}.", residual=trials[-1][2])


def _error_fields(error):
    """The diagnostic attributes of a rotortfe error, to raise one of the same type with a new message."""
    return {k: getattr(error, k) for k in ("residual", "rcond", "threshold") if hasattr(error, k)}


def _near_resonance(est, tol, rcond, amplification, pilot):
    """The periodic estimate with, when it meets tol, the amplified multiplier error if it may matter.

    Near resonance the local estimate cannot see the error of the multiplier nearest 1,
    amplified by 1 / |1 - Lambda| ("Limits" in the module docstring).  It is added when
    rcond < RESONANCE_CHECK, and for the ``pilot`` (a single coarse element, whose
    multipliers may be too far off for its rcond to show a resonance).  ``amplification``:
    a callable giving (discretization, roundoff) of
    :func:`rotortfe.estimate.resonance_amplification` (called only if needed).  Raises
    ConvergenceError when only the roundoff part exceeds tol.
    """
    if est > tol or (rcond >= RESONANCE_CHECK and not pilot):
        return est
    amplified, floor = amplification()
    if math.isinf(amplified) and math.isinf(floor):
        raise ConvergenceError(
            f"periodic(tol=...): a Floquet multiplier lies near 1 (rcond(I - Phi_h) = {rcond:.1e}), and how well "
            "the mesh resolves its distance from 1 cannot be estimated: another mode grows so much over the period "
            "that Phi_h carries the multipliers near 1 only in its roundoff.  Solve on fixed meshes "
            "(periodic(system, nt, ns)) and compare two of them.",
            residual=np.inf,
        )
    if max(est, amplified) <= tol < floor:
        raise ConvergenceError(
            f"periodic(tol=...): the response is limited by roundoff to about {floor:.1e} relative, above "
            f"tol = {tol:.1e}: the system is nearly resonant (rcond(I - Phi_h) = {rcond:.1e}), and the "
            "roundoff of its multipliers is amplified by about 1 / rcond; a finer mesh cannot help.",
            residual=floor,
        )
    return max(est, amplified, floor)


def _result_change(new, old, period):
    """How far periodic result ``new`` is from ``old`` on the same mesh, in the units of tol: the larger of
    max_nodes |dq| / max|q| and max_ends |dq'| / max(max|q'|, 2 pi / T max|q|) (of ``old``)."""
    qmax = float(np.max(np.abs(old.q_nodes)))
    vmax = max(float(np.max(np.abs(old.qdot_ends))), 2 * np.pi / period * qmax)
    return max(float(np.max(np.abs(new.q_nodes - old.q_nodes))) / qmax,
               float(np.max(np.abs(new.qdot_ends - old.qdot_ends))) / vmax)


def _trial_estimate(system, r, extent, tol, floor_nt, pilot):
    """(estimate, sigma) of one trial r of the periodic search: :func:`_periodic_estimate` with the
    near-resonance term (:func:`_near_resonance`); ``floor_nt`` (a list) receives the least NT whose
    end-velocity roundoff floor meets tol / 2 when r's floor does not."""
    est, sigma, floor = _periodic_estimate(system, r, extent)
    if floor > 0.5 * tol:
        floor_nt[:] = [int(np.ceil(r.nt * floor / (0.5 * tol)))]
    # (all multipliers for the pilot, whose rcond may not show a resonance; else those near 1)
    near = RESONANCE_CHECK if r.rcond < RESONANCE_CHECK else None
    est = _near_resonance(est, tol, r.rcond,
                          lambda: resonance_amplification(system, r.nt, r.ns, r.nq, near=near, rcond=r.rcond),
                          pilot=pilot)
    return est, sigma


def periodic_adaptive(system, tol, *, nq=None, method="auto", rcond_min=RCOND_MIN, nt_max=4096, nt_multiple=1):
    """Periodic response to a relative accuracy ``tol`` (NT, NS chosen; module docstring).

    Parameters
    ----------
    system : LinearSystem
    tol : float in [1e-11, 0.1]
        Bound on max over the nodes of |q_h - q| / max|q| and of |q'_h - q'| / max(max|q'|, 2 pi / T max|q|)
        at the element ends.
    nq, method, rcond_min
        As for :func:`rotortfe.periodic`.
    nt_max : int
        Largest NT tried.
    nt_multiple : int
        Try only NT that are multiples of this: for coefficients that are smooth only between
        ``nt_multiple`` equal parts of the period (e.g. a system linearized about a discrete
        solution on that many elements, whose q' jumps at their ends), so that the kinks fall
        on element ends (see "Limits" in the module docstring).

    Returns
    -------
    AdaptivePeriodicResult
        A PeriodicResult with ``tol``, ``error_estimate``, ``cost``, ``trials``.
    """
    tol, nt_max, nt_multiple = _check(system, tol, nt_max, nt_multiple)
    nq = _check_nq(nq)
    _validate.choice(method, "method", _METHODS)
    rcond_min = _validate.real(rcond_min, "rcond_min", minimum=0.0, maximum=1.0)

    def solve(nt, ns):
        return periodic_linear(system, nt, ns, nq, method, rcond_min)

    estimated = []
    floor_nt = []  # the least NT whose end-velocity roundoff floor meets tol / 2 (it falls like h)
    extent = _data_extent(system)

    def estimate(r):
        est, sigma = _trial_estimate(system, r, extent, tol, floor_nt, pilot=not estimated)
        estimated.append(est)
        if est == 0.0:
            return est, None, 0.0
        return est, (np.log(est), sigma, r.nt, r.ns, 1.0), np.log(tol)

    def check(r):  # the same mesh with a rule that resolves the data better (_DataGuard)
        fine = periodic_linear(system, r.nt, r.ns, fine_rule(r.nq, r.nt, data.harmonics), method, rcond_min)
        return _result_change(fine, r, system.period)

    data = _DataGuard(system, tol, nq, True, lambda r: _periodic_amplification(extent, r), check,
                      "periodic(tol=...)")
    r, est, cost, trials = _search(solve, estimate, tol, nt_max, system, "periodic(tol=...)", PERIODIC_SEARCH,
                                   nt_multiple=nt_multiple, data=data,
                                   least_nt=lambda: (lambda ns: floor_nt[0]) if floor_nt else None)
    values = {f.name: getattr(r, f.name) for f in fields(PeriodicResult)}
    return AdaptivePeriodicResult(**values, tol=tol, error_estimate=float(est), cost=cost, trials=trials)


#: floquet(tol=..., bound='max_real') multiplies the estimate's factors (2, and 4 for NT = 1) by this: the
#: least of 1, 2.5, 5 with no case above tol on the six study sets (module docstring)
MAX_REAL_SAFETY = 2.5


def _margin_candidates(exponents, errors, period):
    """The exponents that can hold the largest real part, given an error bound for each: shape (2ND,) bool.

    Exponent k is a candidate when its real part can reach the lowest the largest can be:
    Re eta_h,k + ln(1 + T err_k) / T >= max_j (Re eta_h,j - err_j).  Any other lies below the
    true maximum whatever its error, so |max Re eta_h - max Re eta| <= the largest err_k of the
    candidates.  The upper side is bounded through the multiplier, |Lambda| (1 + T err_k), as
    :attr:`FloquetModes.stable` does: a multiplier at roundoff level (q'' + 8 q' + q = 0:
    3.6e-22 against 0.45) has an exponent floor of ~7 1/rad, linearized, but can reach only
    ~eps ||Phi||, far below the largest.  Exponents of zero multipliers (-inf) never are candidates.
    """
    re = exponents.real
    finite = np.isfinite(re)
    if not finite.any():
        return np.ones(re.shape, dtype=bool)
    errors = np.where(np.isnan(errors), np.inf, errors)  # (an undetermined error may be anything)
    with np.errstate(invalid="ignore", over="ignore"):
        low = np.max(np.where(finite, re - errors, -np.inf))
        return finite & (re + np.log1p(period * errors) / period >= low)


def floquet_adaptive(system, tol, *, nq=None, nt_max=4096, nt_multiple=1, bound="all"):
    """Floquet exponents to an absolute accuracy ``tol`` (NT, NS chosen; module docstring).

    Parameters
    ----------
    system : LinearSystem
    tol : float in [1e-11, 0.1]
        Bound on the error (1/rad) of what ``bound`` names.
    nq : int, optional
    nt_max, nt_multiple : int
        As for :func:`periodic_adaptive`.
    bound : {'all', 'max_real'}
        'all' (default): max_k |eta_h,k - eta_k| over every exponent.  'max_real':
        |max Re eta_h - max Re eta|, the stability margin alone.  The estimate is then the
        largest of the exponents that can hold the largest real part
        (:func:`_margin_candidates`), times MAX_REAL_SAFETY, so a strongly damped mode, whose
        exponent is limited by roundoff (|Lambda| far below the largest), no longer makes a tol
        unreachable: M = I, C = diag(0.1, 300), K = I raises with 'all' at any tol (roundoff
        floor 5.9e4 1/rad), and with 'max_real' returns max Re eta 1.2e-15 off for tol = 1e-4 ...
        1e-10; so does q'' + c q' + q = 0 for c = 5, 6, 8 (multipliers down to 1e-22 of the
        largest).  The other exponents are returned as computed, with the warnings of a fixed
        mesh.

    Returns
    -------
    AdaptiveFloquetResult
        A FloquetResult with ``tol``, ``error_estimate``, ``cost``, ``trials``, ``bound``.
    """
    tol, nt_max, nt_multiple = _check(system, tol, nt_max, nt_multiple)
    nq = _check_nq(nq)
    _validate.choice(bound, "bound", FLOQUET_BOUNDS)
    candidates = {}  # id(trial) -> the exponents its estimate bounds

    corrections = {}
    notes = {}  # id(trial) -> the warnings of its decomposition
    cycles = _cycles(system)
    prior = _floquet_prior(cycles)

    def solve(nt, ns):
        # one condensation per trial: its LU factors also give the discrete adjoints of the
        # estimate; the numbers are those of rotortfe.floquet(system, nt, ns) (same route choice)
        tc = transition_correction(system, nt, ns, nq)
        with warnings.catch_warnings(record=True) as caught:  # re-issued for the returned trial only
            warnings.simplefilter("always", AccuracyWarning)
            lam, eta, vec = floquet_decomposition(tc.transition_matrix, system.period)
        r = FloquetResult(tc.transition_matrix, lam, eta, vec, system.period, nt, ns, tc.nq)
        corrections[id(r)] = tc
        notes[id(r)] = caught
        return r

    def estimate(r):
        factor = _S_FLOQUET_NT1 if r.nt == 1 else _S_FLOQUET
        if bound == "max_real":
            factor *= MAX_REAL_SAFETY
        disc_k = factor * exponent_errors(r, corrections[id(r)], roundoff=False)
        floor_k = factor * exponent_roundoff(r)
        sel = (_margin_candidates(r.exponents, np.maximum(disc_k, floor_k), r.period) if bound == "max_real"
               else np.ones(disc_k.shape, dtype=bool))
        candidates[id(r)] = sel
        disc, floor = float(np.max(disc_k[sel])), float(np.max(floor_k[sel]))
        if disc <= tol < floor:
            # resolved, but roundoff alone exceeds tol (on a coarse mesh the eigenvectors can look
            # ill-conditioned without being so: refine until the discretization itself meets tol)
            raise ConvergenceError(
                f"floquet(tol=...): the {'largest real part is' if bound == 'max_real' else 'exponents are'} "
                f"limited by roundoff to about {floor / factor:.1e}, "
                f"above tol = {tol:.1e}; a finer mesh cannot help.  Either the multipliers are ill-conditioned "
                f"(e.g. a double one: condition number of the eigenvectors {np.linalg.cond(r.eigenvectors):.1e}) "
                f"or they span too many orders of magnitude for double precision (|Lambda| from "
                f"{np.abs(r.multipliers).min():.1e} to {np.abs(r.multipliers).max():.1e}: a strongly "
                "decaying mode is resolved only to eps ||Phi|| / |Lambda|)."
                + ("  tol bounds every exponent; if the stability is what you need, bound='max_real' bounds the "
                   "largest real part alone, and a fixed mesh, rotortfe.floquet(system, nt, ns), returns every "
                   "exponent, with an AccuracyWarning for the unresolved ones." if bound == "all" else ""),
                residual=floor / factor,
            )
        est = max(disc, floor)
        if est == 0.0:
            return est, None, 0.0
        # a non-finite estimate (defective multipliers) counts as an unresolved trial
        log_e = np.log(est) if np.isfinite(est) else 0.0
        return est, (log_e, -prior, r.nt, r.ns, 1.0), np.log(tol)

    def check(r):  # the same mesh with a rule that resolves the data better (_DataGuard)
        fine = transition_correction(system, r.nt, r.ns, fine_rule(r.nq, r.nt, data.harmonics)).transition_matrix
        lam = np.linalg.eigvals(fine)
        # each exponent against the nearest of the finer rule's (multipliers compared: no branch of
        # log); multipliers below roundoff of the largest (e.g. underflowed to 0) have no digits to compare
        # (with bound='max_real', only the exponents the estimate bounds)
        mine = r.multipliers[candidates[id(r)] & (np.abs(r.multipliers) > ROUNDOFF_ABSOLUTE * np.abs(r.multipliers).max())]
        lam = lam[np.abs(lam) > ROUNDOFF_ABSOLUTE * np.abs(lam).max()]
        with np.errstate(divide="ignore"):
            ratio = np.abs(np.log(mine[:, None] / lam[None, :].astype(complex)))
        return float(ratio.min(axis=1).max()) / system.period

    extent = _data_extent(system)
    data = _DataGuard(system, tol, nq, False, lambda r: _floquet_amplification(system, extent), check,
                      "floquet(tol=...)")
    r, est, cost, trials = _search(solve, estimate, tol, nt_max, system, "floquet(tol=...)", FLOQUET_SEARCH,
                                   cycles=lambda: cycles, nt_multiple=nt_multiple, data=data)
    for w in notes[id(r)]:
        warnings.warn(w.message, w.category, stacklevel=3)
    values = {f.name: getattr(r, f.name) for f in fields(FloquetResult)}
    return AdaptiveFloquetResult(**values, tol=tol, error_estimate=float(est), cost=cost, trials=trials, bound=bound)
