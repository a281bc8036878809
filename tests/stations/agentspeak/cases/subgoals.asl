// subgoals stack on the same intention; their bindings come back to the caller
!start.
+!start <- !sum(4, R); .print("sum 4 = ", R); !fact(5, F); .print("5! = ", F); !pair(A, B); .print(A, " ", B).
+!sum(0, 0).
+!sum(N, R) : N > 0 <- !sum(N - 1, R1); R = R1 + N.
+!fact(0, 1).
+!fact(N, F) : N > 0 <- !fact(N-1, F1); F = N * F1.
+!pair(x, Y) <- Y = y.
