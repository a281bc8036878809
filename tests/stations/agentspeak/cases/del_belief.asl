// -b as Jason: the literal as written gets source(self) unless it names a source; it must be
// believed (annotations a subset), those annotations go (the belief with them when no source
// is left), the -b event is that literal, and the plan's variables keep what matching the
// belief bound (Jason 3.3.2 joins them back once the same-focus -b event is handled).
// Expected output: Jason 3.3.2's
p(1)[a, b, source(bob)].
q(1)[source(bob)].
q(2).
!start.
+!start <-
    +p(1)[new]; .findall(A, p(1)[A], L1); .print(L1);
    -p(1)[source(bob)]; .findall(A, p(1)[A], L2); .print(L2);
    -p(1)[a]; .findall(A, p(1)[A], L3); .print(L3);
    -p(1);
    -q(X); .print("X bound: ", X); .findall(Y, q(Y), L4); .print(L4);
    -q(1)[source(B)]; .print("B bound: ", B); .findall(Y, q(Y), L5); .print(L5).
-p(X)[A|R] <- .print("-p(", X, ") ", A, " ", R).
-q(X)[source(S)] <- .print("-q(", X, ") from ", S).
