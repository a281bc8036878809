// bindings made by a failure plan -!g reach the goals that called g, as a normal return of g
// would (Jason's TestPlanFailure); what g's own plan bound before failing does not.
// Expected output: Jason 3.3.2's
!test.
!answer.
!err.
!inner.
+!test <- !g1(X); .print(endtest); .print(end(X)).
+!g1(X) <- .print(inig1); !g2(X); .print(endg1(X)).
+!g2(X) <- .print(inig2); !g3(X); .print(endg2(X)).
+!g3(X) <- .print(inig3); !g4(X); .print(endg3(X)).
+!g4(X) <- .print(inig4); !g5(X); .print(endg4(X)).
+!g5(_) <- .fail.
-!g3(failure)[error(ia_failed)] <- .print(infailg3).

+!answer <- !h(A, B); .print(answer(A)); if (.ground(B)) { .print(b_bound) } else { .print(b_free) }.
+!h(X, Y) <- Y = early; .fail.
-!h(X, Y) <- if (.ground(Y)) { .print(y_bound) } else { .print(y_free) }; X = 42.

+!err <- !e(E, C); .print(err(E)); .print(C).
+!e(_, _) <- X = 1 / 0; .fail.
-!e(E, C)[error(E), code(C)] <- .print(in_e).

+!inner <- !k(Z); .print(inner(Z)).
+!k(Z) <- !m(Z); .print(never).
+!m(_) <- .fail.
-!k(Z) <- !deeper(Z); .print(k_recovered(Z)).
+!deeper(Z) <- Z = deep.
