!start.
+!start <- .random(X); .random(Y); if (X \== Y & X >= 0 & X < 1) { .print("two draws in [0,1)") };
    .random([a, b, c], P); if (.member(P, [a, b, c])) { .print("pick ok") }.
