// ++b and --b raise their event as a new intention (Jason's addBelNewFocus, delBelNewFocus)
// and --b leaves the plan's variables unbound; +<b adds at the front, +>b at the end.
// Expected output: Jason 3.3.2's
q(1).
!start.
+!start <- ++a; .print(s1); .print(s2); --a; .print(s3); --q(X); .print(s4, X); .print(s5);
    +<p(1); +>p(2); +<p(0); .findall(P, p(P), L); .print(L).
+a <- .print(plus_a).
-a <- .print(minus_a).
-q(V) <- .print(minus_q, V).
